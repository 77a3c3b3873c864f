"""Pose encoders on the 18 × (x, y, confidence) keypoints: the 2023 CNN (method §6) and the follow-up
models' MLP (method §14)."""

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


class PoseCNN(nn.Module):
    """The 2023 pose encoder (method §6): [N, 1, 18, 3] → [N, 20], convolutions along the keypoint axis."""

    def __init__(self, embedding: int = 20):
        super().__init__()
        self.features = nn.Sequential(
            nn.Conv2d(1, 16, (3, 1)),
            nn.Conv2d(16, 16, (3, 1)),
            nn.LeakyReLU(),
            nn.MaxPool2d((2, 1)),
            nn.Conv2d(16, 32, (3, 1)),
            nn.Conv2d(32, 32, (3, 1)),
            nn.LeakyReLU(),
            nn.MaxPool2d(2),
            nn.Flatten(),
        )
        flat = self.features(torch.zeros(1, 1, 18, 3)).shape[1]
        self.project = nn.Sequential(nn.Linear(flat, 24), nn.LeakyReLU(), nn.Linear(24, embedding))
        self.out_features = embedding

    def forward(self, poses: torch.Tensor) -> torch.Tensor:
        return self.project(self.features(poses))
