"""Pose encoders on the 18 × (x, y, confidence) keypoints (method §14)."""

from __future__ import annotations

import torch
from torch import nn

from addressee.models.blocks.activations import activation


class PoseMLP(nn.Module):
    """[N, 1, 18, 3] or [N, 18, 3] → [N, out_features]: the 54 values (keypoint by keypoint: x, y, c) →
    Linear(hidden) → activation → Linear(out_features)."""

    def __init__(self, out_features: int = 20, hidden: int = 32, activation_name: str = "tanh", n_values: int = 54):
        super().__init__()
        self.project = nn.Sequential(
            nn.Linear(n_values, hidden), activation(activation_name), nn.Linear(hidden, out_features)
        )
        self.out_features = out_features

    def forward(self, poses: torch.Tensor) -> torch.Tensor:
        return self.project(poses.flatten(1))
