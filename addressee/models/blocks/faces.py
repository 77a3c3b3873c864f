"""Face encoders on the stored 50×50 crops (method §14). The ViT is in `vit.py`."""

from __future__ import annotations

import torch
from torch import nn

from addressee.models.blocks.activations import activation


class FaceCNN50(nn.Module):
    """The follow-up models' face CNN: [N, 3, 50, 50] → [N, out_features].

    Four 5×5 convolutions (channels 8/16/32/64 for the `large` size the models use), an activation after
    each, a 2×2 max-pool and dropout after the second and the fourth: 50 → 46 → 42 → 21 → 17 → 13 → 6, so
    6·6·64 = 2,304 features → Linear(hidden) → activation → Linear(out_features)."""

    def __init__(
        self,
        out_features: int = 32,
        hidden: int = 256,
        channels: tuple[int, int, int, int] | list[int] = (8, 16, 32, 64),
        activation_name: str = "tanh",
        dropout: float = 0.2,
        image_size: int = 50,
    ):
        super().__init__()
        c = [3, *channels]
        self.features = nn.Sequential(
            nn.Conv2d(c[0], c[1], 5),
            activation(activation_name),
            nn.Conv2d(c[1], c[2], 5),
            activation(activation_name),
            nn.MaxPool2d(2, 2),
            nn.Dropout(dropout),
            nn.Conv2d(c[2], c[3], 5),
            activation(activation_name),
            nn.Conv2d(c[3], c[4], 5),
            activation(activation_name),
            nn.MaxPool2d(2, 2),
            nn.Dropout(dropout),
            nn.Flatten(),
        )
        with torch.no_grad():
            flat = self.features(torch.zeros(1, 3, image_size, image_size)).shape[1]
        self.project = nn.Sequential(
            nn.Linear(flat, hidden), activation(activation_name), nn.Linear(hidden, out_features)
        )
        self.image_size, self.out_features = image_size, out_features

    def forward(self, faces: torch.Tensor) -> torch.Tensor:
        return self.project(self.features(faces))
