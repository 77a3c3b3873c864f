"""The network, top to bottom: five parts, each one class of `addressee/models/blocks/` and one YAML file
under `conf/model/<part>/`.

    faces [B, T, 3, S, S] ─ face encoder ─ [B, T, F] ─┐
                                                      ├─ merge ─ [B, T, M] ─ temporal ─ [B, D] ─ head ─ log-probs [B, C]
    poses [B, T, 1, 18, 3] ─ pose encoder ─ [B, T, P] ─┘

Every model is such a composition: the 2023 paper's four fusions (method §6; conf/fusion/ picks their
parts), IAE, XAE and XAE's ablations (method §14; conf/model/<name>.yaml). An encoder the merge does
not use is absent (None), and so is its input. `models/assembly.py` builds the network from its config.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, cast

import torch
from torch import nn

from addressee.models.protocol import TrainedRun


class MergeThenTemporal(nn.Module):
    """The fusion: the per-frame merge, then the temporal part. `fusion(face [B, T, F], pose [B, T, P]) →
    [B, D]`, either input None where the merge does not use it."""

    def __init__(self, merge: nn.Module, temporal: nn.Module):
        super().__init__()
        self.merge: Any = merge  # a merge of blocks/merges.py (forward_with_weights, out_features, uses)
        self.temporal: Any = temporal  # a temporal part of blocks/temporal.py
        self.out_features = int(temporal.out_features)  # type: ignore[arg-type]  # an int attribute of the part

    def forward(self, face: torch.Tensor | None, pose: torch.Tensor | None) -> torch.Tensor:
        return self.temporal(self.merge(face, pose))

    def forward_with_weights(
        self, face: torch.Tensor | None, pose: torch.Tensor | None
    ) -> tuple[torch.Tensor, torch.Tensor | None, torch.Tensor | None]:
        """→ (features [B, D], modality weights [B, T, 2] or None, frame weights [B, T] or None)."""
        merged, modality = self.merge.forward_with_weights(face, pose)
        out, frames = self.temporal.forward_with_weights(merged)
        return out, modality, frames


class AddresseeNet(nn.Module):
    """Face encoder, pose encoder, merge, temporal part, classifier head (see the module docstring); the
    one network class, implementing `models.protocol.Network`.

    `merge`, `temporal` and `head` are factories (Hydra partials) called with the sizes of the part
    before: `merge(face_features, pose_features)`, `temporal(in_features)`, `head(in_features, n_classes)`,
    so that no size is written twice. `transform(faces=…)` makes the model's input transform (store
    tensors → network inputs). `name` is the model in a word, `title` in a phrase."""

    def __init__(
        self,
        name: str,
        title: str,
        classes: tuple[str, ...],
        head_name: str,
        face_encoder: nn.Module | None,
        pose_encoder: nn.Module | None,
        merge: Callable[..., nn.Module],
        temporal: Callable[..., nn.Module],
        head: Callable[..., nn.Module],
        transform: Callable[..., nn.Module],
    ):
        super().__init__()
        self.name, self.title, self.head_name, self.classes = name, title, head_name, tuple(classes)
        self.run: TrainedRun | None = None  # set by the loader: where the trained weights came from
        self.face_encoder, self.pose_encoder = face_encoder, pose_encoder
        face_features = cast(int, face_encoder.out_features) if face_encoder is not None else None
        pose_features = cast(int, pose_encoder.out_features) if pose_encoder is not None else None
        merged = merge(face_features, pose_features)
        self.fusion = MergeThenTemporal(merged, temporal(merged.out_features))
        self.head = head(self.fusion.out_features, len(self.classes))
        self._transform = transform

    def input_transform(self) -> nn.Module:
        """A new input transform of this network (training mode: it draws the augmentation)."""
        return self._transform(faces=self.face_encoder is not None)

    def eval_transform(self) -> nn.Module:
        """The input transform in evaluation mode (no augmentation)."""
        return self.input_transform().eval()

    def use_channels_last(self) -> AddresseeNet:
        """The face encoder's convolutions in channels-last memory format, where it has that fast path."""
        fast = getattr(self.face_encoder, "use_channels_last", None)
        if fast is not None:
            fast()
        return self

    def _per_frame(self, encoder: nn.Module | None, x: torch.Tensor | None, what: str) -> torch.Tensor | None:
        """[B, T, …] → [B, T, features] by `encoder` frame by frame; None where the network has no such encoder."""
        if encoder is None:
            return None
        if x is None:
            raise ValueError(f"the {self.name} model uses the {what}: its input may not be None")
        b, t = x.shape[:2]
        return encoder(x.flatten(0, 1)).view(b, t, -1)

    def embed(self, faces: torch.Tensor | None, poses: torch.Tensor | None):
        """Per-frame embeddings: [B, T, F] and [B, T, P] (None for a modality the network does not use)."""
        return self._per_frame(self.face_encoder, faces, "face"), self._per_frame(self.pose_encoder, poses, "pose")

    def forward(self, faces: torch.Tensor | None, poses: torch.Tensor | None) -> torch.Tensor:
        """faces [B, T, 3, S, S] (normalised), poses [B, T, 1, 18, 3] → log-probabilities [B, C]. A modality
        the network does not use may be None."""
        return self.head(self.fusion(*self.embed(faces, poses)))

    def explain(self, faces: torch.Tensor, poses: torch.Tensor) -> dict[str, Any]:
        """The forward pass with the model's own explanations: `log_probs` [B, C]; `modality` [B, T, 2]
        (face, pose weights per frame) or None; `frames` α [B, T] or None; `face_attention` [B, T, 144] —
        the ViT's class-token attention over the patches, last block, mean over heads — or None."""
        face_attention = None
        with_attention = getattr(self.face_encoder, "forward_with_attention", None)
        if with_attention is not None:
            b, t = faces.shape[:2]
            flat, attention = with_attention(faces.flatten(0, 1))
            face: torch.Tensor | None = flat.view(b, t, -1)
            face_attention = attention[:, -1].mean(dim=1).view(b, t, -1)
            pose = self._per_frame(self.pose_encoder, poses, "pose")
        else:
            face, pose = self.embed(faces, poses)
        features, modality, frames = self.fusion.forward_with_weights(face, pose)
        return {
            "log_probs": self.head(features),
            "modality": modality,
            "frames": frames,
            "face_attention": face_attention,
        }


def count_parameters(net: nn.Module) -> int:
    return sum(p.numel() for p in net.parameters() if p.requires_grad)
