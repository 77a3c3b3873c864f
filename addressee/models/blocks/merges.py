"""Merges: per frame, the face and pose embeddings [B, T, F], [B, T, P] → what the temporal part reads,
usually one vector [B, T, M].

Each merge is built as `Merge(face_features, pose_features, **its YAML's params)` and says its
`out_features` and the modalities it `uses` (a network builds only those encoders); `forward_with_weights`
also returns its explanation (None for a merge that has none). The 2023 fusions (method §6) are merges
too: the intermediate fusion repeats the pose, the one-modality fusions select one, and the late fusion
keeps the two apart for a temporal part per modality (blocks/temporal.py, `TwoStreamLSTM`)."""

from __future__ import annotations

import math
from typing import Any

import torch
from torch import nn

from addressee.models.blocks.activations import activation

BOTH = ("face", "pose")


class Unweighted(nn.Module):
    """A merge without an explanation of its own."""

    uses: tuple[str, ...] = BOTH

    def forward_with_weights(self, face: torch.Tensor | None, pose: torch.Tensor | None) -> tuple[Any, None]:
        return self(face, pose), None


class Concat(Unweighted):
    """face ⊕ pose: M = F + P (the IAE model and the ablations without the face-versus-pose attention)."""

    def __init__(self, face_features: int, pose_features: int):
        super().__init__()
        self.out_features = face_features + pose_features

    def forward(self, face: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:
        return torch.cat([face, pose], dim=-1)


class RepeatConcat(Unweighted):
    """The 2023 intermediate fusion's merge (method §6, Exp. 1.a): face ⊕ the pose repeated `pose_repeat`
    times, M = F + pose_repeat · P (578 + 29·20 = 1,158). The repetition gives the 20-d pose as much room
    as the 578-d face."""

    def __init__(self, face_features: int, pose_features: int, pose_repeat: int = 29):
        super().__init__()
        self.pose_repeat = pose_repeat
        self.out_features = face_features + pose_repeat * pose_features

    def forward(self, face: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:
        return torch.cat([face, pose.repeat(1, 1, self.pose_repeat)], dim=-1)


class FaceOnly(Unweighted):
    """The face embedding alone (the 2023 face-only fusion, Exp. 1.c): M = F; no pose encoder is built."""

    uses = ("face",)

    def __init__(self, face_features: int, pose_features: int | None = None):
        super().__init__()
        self.out_features = face_features

    def forward(self, face: torch.Tensor, pose: None = None) -> torch.Tensor:
        return face


class PoseOnly(Unweighted):
    """The pose embedding alone (the 2023 pose-only fusion, Exp. 1.d): M = P; no face encoder is built."""

    uses = ("pose",)

    def __init__(self, face_features: int | None, pose_features: int):
        super().__init__()
        self.out_features = pose_features

    def forward(self, face: None, pose: torch.Tensor) -> torch.Tensor:
        return pose


class Apart(Unweighted):
    """Both embeddings kept apart, (face [B, T, F], pose [B, T, P]), for a temporal part per modality (the
    2023 late fusion, Exp. 1.b); `out_features` is the pair (F, P)."""

    def __init__(self, face_features: int, pose_features: int):
        super().__init__()
        self.out_features = (face_features, pose_features)

    def forward(self, face: torch.Tensor, pose: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return face, pose


class ModalityAttention(nn.Module):
    """XAE's face-versus-pose attention (method §14, *fvp*): both embeddings have the same size F; a shared
    key projection (F → key_features) and an inner layer (key_features → inner, activation) score each
    modality per frame with one number; a softmax over {face, pose} gives the two weights, and the frame's
    vector is their weighted sum (M = F). The weights [B, T, 2] (face, pose) are the modality explanation.

    Initialised as the reference module: the inner weights uniform in ±1/√key_features, its bias standard
    normal, the scoring vector uniform in ±1/√F."""

    uses = BOTH

    def __init__(
        self,
        face_features: int,
        pose_features: int,
        key_features: int = 20,
        inner: int = 14,
        activation_name: str = "relu",
    ):
        super().__init__()
        if face_features != pose_features:
            raise ValueError(
                f"the face-versus-pose attention weighs two embeddings of one size, not {face_features} and "
                f"{pose_features}: give the pose encoder out_features={face_features}"
            )
        self.key = nn.Linear(face_features, key_features)
        self.inner = nn.Linear(key_features, inner)
        self.score = nn.Linear(inner, 1, bias=False)
        with torch.no_grad():
            nn.init.normal_(self.inner.bias)
            bound = 1.0 / math.sqrt(face_features)
            nn.init.uniform_(self.score.weight, -bound, bound)
        self.activation = activation(activation_name)
        self.out_features = face_features

    def weights(self, face: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:
        """[B, T, 2]: the softmax over (face, pose) of each frame."""
        scores = [self.score(self.activation(self.inner(self.key(x)))) for x in (face, pose)]
        return torch.softmax(torch.cat(scores, dim=-1), dim=-1)

    def forward_with_weights(self, face: torch.Tensor, pose: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        w = self.weights(face, pose)
        return face * w[..., :1] + pose * w[..., 1:], w

    def forward(self, face: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:
        return self.forward_with_weights(face, pose)[0]
