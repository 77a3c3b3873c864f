"""The follow-up models' input transform (conf/input/faces50.yaml, method §14): the stored 50×50 crop as it
is, normalised with the corpus statistics; in training, per image rotation → colour jitter → Gaussian blur
(image_ops.py), and the per-sequence pose shift."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
from torch import nn

from addressee.models.image_ops import blur_normalised, blur_sigmas, color_jitter, random_rotation
from addressee.models.transform import shift_poses

FACE_MEAN = (0.5709, 0.4786, 0.4259)
FACE_STD = (0.2066, 0.2014, 0.1851)


@dataclass(frozen=True)
class Augment50:
    """The face settings of the follow-up models' input transform (conf/input/faces50.yaml): the corpus
    statistics it normalises with, and the training augmentation's ranges. `rotation=0`, all four jitter
    amounts 0, `blur_kernel=1` switch an op off."""

    mean: tuple[float, float, float] = FACE_MEAN
    std: tuple[float, float, float] = FACE_STD
    rotation: float = 25.0
    brightness: float = 0.2
    contrast: float = 0.4
    saturation: float = 0.45
    hue: float = 0.135
    blur_kernel: int = 7
    blur_sigma: tuple[float, float] = (0.1, 0.8)

    def __post_init__(self) -> None:
        if len(self.mean) != 3 or len(self.std) != 3:
            raise ValueError("mean and std take one value per RGB channel")
        for name in ("mean", "std", "blur_sigma"):  # YAML gives lists: hashable tuples of floats
            object.__setattr__(self, name, tuple(float(v) for v in getattr(self, name)))
        object.__setattr__(self, "blur_kernel", int(self.blur_kernel))


def transform_faces50(
    faces: torch.Tensor, train: bool, settings: Augment50 = Augment50(), generator: torch.Generator | None = None
) -> torch.Tensor:
    """uint8 faces [B, T, H, W, 3] RGB → normalised float32 [B, T, 3, H, W] (no resize).

    Training: each of the B·T images gets its own rotation, colour jitter and blur (drawn in that order); then
    (x − mean) / std per channel. The rotation runs on the uint8 pixels (it only moves them); the normalisation
    is folded into the blur's second pass when the blur is on."""
    b, t, h, w, c = faces.shape
    s = settings
    images = faces.reshape(b * t, h, w, c).permute(0, 3, 1, 2).contiguous()
    mean_t = torch.tensor(s.mean, device=images.device, dtype=torch.float32)
    std_t = torch.tensor(s.std, device=images.device, dtype=torch.float32)
    if train:
        images = random_rotation(images, s.rotation, generator)
    out = images.float().div_(255.0)
    if train:
        out = color_jitter(out, s.brightness, s.contrast, s.saturation, s.hue, generator)
        if s.blur_kernel != 1:
            sigmas = blur_sigmas(out.shape[0], s.blur_sigma, out.device, generator)
            return blur_normalised(out, s.blur_kernel, sigmas, 1.0 / std_t, -mean_t / std_t).reshape(b, t, c, h, w)
    return ((out - mean_t.view(1, 3, 1, 1)) / std_t.view(1, 3, 1, 1)).reshape(b, t, c, h, w)


class FaceTransform50(nn.Module):
    """Store tensors → the follow-up models' inputs, called like `InputTransform`: faces uint8
    [B, T, 50, 50, 3] → normalised float [B, T, 3, 50, 50] (None with `faces=False` or no faces), poses
    [B, T, 18, 3] → [B, T, 1, 18, 3]. `settings`: the fields of `Augment50` (mean, std, rotation, …).

    Training mode (`module.train()`) draws per image rotation → colour jitter → blur, then the per-sequence
    pose shift (faces first, then poses: the order of the random draws is part of a seeded run); evaluation
    mode only normalises, deterministic."""

    def __init__(self, faces: bool = True, pose_shift: bool = True, **settings: Any):
        super().__init__()
        self.image_size = 50
        self.faces, self.pose_shift = bool(faces), bool(pose_shift)
        self.settings = Augment50(**settings)

    def forward(self, faces: torch.Tensor | None, poses: torch.Tensor) -> tuple[torch.Tensor | None, torch.Tensor]:
        """faces uint8 [B, T, 50, 50, 3], poses float32 [B, T, 18, 3] → faces float [B, T, 3, 50, 50] (None
        without faces), poses [B, T, 1, 18, 3]."""
        out_faces = None
        if self.faces and faces is not None:
            out_faces = transform_faces50(faces, self.training, self.settings)
        if self.training and self.pose_shift:
            poses = shift_poses(poses)
        return out_faces, poses.unsqueeze(2)
