"""The network cut where a stream needs it: a per-frame part and a temporal part (method §13).

    face uint8 [N, 50, 50, 3] ┐                                        embeddings [B, T, F]
    pose float32 [N, 18, 3]   ┴─ FrameEncoder ─ embedding [N, F]  …  ─── TemporalHead ─ log-probs [B, C]

`FrameEncoder` holds the evaluation input transform (§5: resize, normalise) and the per-frame CNNs; its
embedding is the face embedding followed by the pose embedding (either absent when the fusion does not
use it). `TemporalHead` is the fusion and the head. Both share the weights of the network they
are cut from, and together compute exactly its forward pass: a live stream encodes each frame once, when
it arrives, and runs only the temporal part when a window is complete. `SequenceModel` is the input
transform and the whole network in one, as the offline test runs it (the export's third graph).
"""

from __future__ import annotations

from typing import cast

import torch
from torch import nn

from addressee.models.protocol import Network


def features(encoder: nn.Module | None) -> int:
    """An encoder's embedding size (0 for a modality the network does not use)."""
    return int(cast(int, encoder.out_features)) if encoder is not None else 0


class FrameEncoder(nn.Module):
    """Store-format frames → embeddings [N, F]: F = 578 (face) + 20 (pose), or one of the two."""

    def __init__(self, net: Network):
        super().__init__()
        self.face_encoder, self.pose_encoder = net.face_encoder, net.pose_encoder
        self.transform = net.eval_transform()
        self.face_features: int = features(net.face_encoder)
        self.pose_features: int = features(net.pose_encoder)
        self.out_features: int = self.face_features + self.pose_features

    def forward(self, face: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:
        """face uint8 [N, 50, 50, 3] RGB, pose float32 [N, 18, 3] (normalised, as the store holds them)."""
        self.transform.eval()  # never the training augmentation here
        faces, poses = self.transform(face[:, None], pose[:, None])  # as one-frame sequences
        parts = []
        if self.face_encoder is not None:
            parts.append(self.face_encoder(faces[:, 0]))
        if self.pose_encoder is not None:
            parts.append(self.pose_encoder(poses[:, 0]))
        return torch.cat(parts, dim=-1)


class TemporalHead(nn.Module):
    """Frame embeddings [B, T, F] (as `FrameEncoder` makes them) → log-probabilities [B, C]."""

    def __init__(self, net: Network, face_features: int):
        super().__init__()
        self.fusion, self.head = net.fusion, net.head
        self.uses_face, self.uses_pose = net.face_encoder is not None, net.pose_encoder is not None
        self.face_features = face_features

    def forward(self, embeddings: torch.Tensor) -> torch.Tensor:
        face = embeddings[..., : self.face_features] if self.uses_face else None
        pose = embeddings[..., self.face_features :] if self.uses_pose else None
        return self.head(self.fusion(face, pose))


def split_network(net: Network) -> tuple[FrameEncoder, TemporalHead]:
    """`net` as its per-frame and temporal parts (sharing its weights), both in evaluation mode."""
    encoder = FrameEncoder(net).eval()
    return encoder, TemporalHead(net, encoder.face_features).eval()


class SequenceModel(nn.Module):
    """Store-format sequences → log-probabilities: the evaluation input transform and the whole network,
    as the offline test runs them (one graph, for runtimes that score whole sequences)."""

    def __init__(self, net: Network):
        super().__init__()
        self.net = net
        self.transform = net.eval_transform()

    def forward(self, faces: torch.Tensor, poses: torch.Tensor) -> torch.Tensor:
        """faces uint8 [B, T, 50, 50, 3] RGB, poses float32 [B, T, 18, 3] → log-probabilities [B, C]."""
        self.transform.eval()
        return self.net(*self.transform(faces, poses))
