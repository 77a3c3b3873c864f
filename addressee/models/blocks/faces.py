"""Face encoders: the 2023 CNN on the crop resized to 160×160 (method §6) and the follow-up models' CNN on
the stored 50×50 crop (method §14). The ViT is in `vit.py`."""

from __future__ import annotations

import torch
from torch import nn

from addressee.models.blocks.activations import activation
from addressee.models.blocks.conv_tanh import conv_tanh, dropout_mask, fused_available


def _block(c_in: int, c_mid: int, c_out: int, activation_name: str, dropout: float) -> list[nn.Module]:
    """Two 5×5 convolutions, each with its activation, a 2×2 max-pool and dropout (FaceCNN50's halves)."""
    return [
        nn.Conv2d(c_in, c_mid, 5),
        activation(activation_name),
        nn.Conv2d(c_mid, c_out, 5),
        activation(activation_name),
        nn.MaxPool2d(2, 2),
        nn.Dropout(dropout),
    ]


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
            *_block(c[0], c[1], c[2], activation_name, dropout),
            *_block(c[2], c[3], c[4], activation_name, dropout),
            nn.Flatten(),
        )
        with torch.no_grad():
            flat = self.features(torch.zeros(1, 3, image_size, image_size)).shape[1]
        self.project = nn.Sequential(
            nn.Linear(flat, hidden), activation(activation_name), nn.Linear(hidden, out_features)
        )
        self.image_size, self.out_features = image_size, out_features
        self.fused_tanh = activation_name == "tanh"

    def forward(self, faces: torch.Tensor) -> torch.Tensor:
        if self.training and self.fused_tanh and fused_available(faces):
            return self.project(self._fused_features(faces))
        return self.project(self.features(faces))

    def _fused_features(self, faces: torch.Tensor) -> torch.Tensor:
        """`self.features` in training, with fewer passes over memory (conv_tanh.py): channels-last,
        each convolution and its tanh as one oneDNN call, and dropout masks drawn from uniforms."""
        x = faces.contiguous(memory_format=torch.channels_last)
        for layer in self.features:
            if isinstance(layer, nn.Conv2d):
                x = conv_tanh(x, layer)
            elif isinstance(layer, nn.Dropout):
                x = dropout_mask(x, layer.p)
            elif not isinstance(layer, nn.Tanh):  # the tanh is applied with the convolution before it
                x = layer(x)
        return x


#: The smallest face size FaceCNN160's convolutions and pools leave a feature map for: ((S − 10) // 2 − 6) // 2 ≥ 1.
MIN_IMAGE_SIZE = 26


class FaceCNN160(nn.Module):
    """The 2023 face encoder (method §6): [N, 3, S, S] → [N, 578], S = 160 in the paper. No activation after
    the first convolution of each block; the flatten size follows S (16·34·34 = 18,496 at 160)."""

    def __init__(self, image_size: int = 160, hidden: int = 4624, embedding: int = 578):
        super().__init__()
        if image_size < MIN_IMAGE_SIZE:
            raise ValueError(
                f"image_size {image_size} is below the face CNN's minimum of {MIN_IMAGE_SIZE} pixels "
                "(input.image_size sets it)"
            )
        self.features = nn.Sequential(
            nn.Conv2d(3, 6, 7),
            nn.Conv2d(6, 8, 5),
            nn.LeakyReLU(),
            nn.MaxPool2d(2),
            nn.Conv2d(8, 12, 5),
            nn.Conv2d(12, 16, 3),
            nn.LeakyReLU(),
            nn.MaxPool2d(2),
            nn.Flatten(),
        )
        with torch.no_grad():
            flat = self.features(torch.zeros(1, 3, image_size, image_size)).shape[1]
        self.project = nn.Sequential(nn.Linear(flat, hidden), nn.LeakyReLU(), nn.Linear(hidden, embedding))
        self.image_size, self.out_features = image_size, embedding
        self.channels_last = False

    def use_channels_last(self) -> FaceCNN160:
        """Convolutions in channels-last memory format (NHWC): oneDNN's fast layout on CPUs, no reorders
        around every convolution and pooling. Same parameters, same state dict."""
        self.features.to(memory_format=torch.channels_last)  # type: ignore[call-overload]  # torch's stubs lack it
        self.channels_last = True
        return self

    def forward(self, faces: torch.Tensor) -> torch.Tensor:
        if self.channels_last:
            faces = faces.contiguous(memory_format=torch.channels_last)
        return self.project(self.features(faces))
