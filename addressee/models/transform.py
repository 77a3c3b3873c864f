"""The model's input transform (method §5), as an `nn.Module` shared by training, evaluation, serving and
export: uint8 50×50 RGB crops as the store holds them → normalised float 160×160, and poses
[B, T, 18, 3] → the pose encoder's [B, T, 1, 18, 3]. In training mode (`module.train()`) it also draws
the online augmentation: pose shift, random invert, random sharpness. Batched tensor work on whatever
device the batch is on.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


class InputTransform(nn.Module):
    """Store tensors → network inputs. `faces=False` (a model without a face encoder) passes no faces.

    Training mode draws the augmentation per image (faces first, then the pose shift: the order of the
    random draws is part of a seeded run); evaluation mode is deterministic (resize + normalise)."""

    def __init__(
        self,
        image_size: int = 160,
        faces: bool = True,
        pose_shift: bool = True,
        invert_p: float = 0.1,
        sharpness_p: float = 0.2,
        sharpness_factor: float = 2.0,
    ):
        super().__init__()
        self.image_size, self.faces, self.pose_shift = int(image_size), bool(faces), bool(pose_shift)
        self.invert_p, self.sharpness_p, self.sharpness_factor = invert_p, sharpness_p, sharpness_factor

    def forward(self, faces: torch.Tensor | None, poses: torch.Tensor) -> tuple[torch.Tensor | None, torch.Tensor]:
        """faces uint8 [B, T, 50, 50, 3], poses float32 [B, T, 18, 3] → faces float [B, T, 3, S, S] (None
        without a face encoder), poses [B, T, 1, 18, 3]."""
        out_faces = None
        if self.faces and faces is not None:
            out_faces = transform_faces(
                faces, self.training, self.image_size, self.invert_p, self.sharpness_p, self.sharpness_factor
            )
        if self.training and self.pose_shift:
            poses = shift_poses(poses)
        return out_faces, poses.unsqueeze(2)


def shift_poses(poses: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
    """method §5 pose shift on poses [B, T, 18, 3]: one offset per sequence, uniform in
    [−1 − min x, 1 − max x] over its detected keypoints, added to every detected keypoint's x."""
    detected = poses[..., 2] > 0  # [B, T, 18]
    x = poses[..., 0]
    inf = torch.finfo(poses.dtype).max
    low = -1.0 - torch.where(detected, x, inf).amin(dim=(1, 2))
    high = 1.0 - torch.where(detected, x, -inf).amax(dim=(1, 2))
    any_detected = detected.any(dim=2).any(dim=1)
    low = torch.where(any_detected, low, torch.zeros_like(low))
    high = torch.where(any_detected, high, torch.zeros_like(high))
    u = torch.rand(poses.shape[0], device=poses.device, dtype=poses.dtype, generator=generator)
    offset = (low + u * (high - low)).clamp(min=low, max=high)  # clamp: no rounding past ±1
    shifted = poses.clone()
    shifted[..., 0] = torch.where(detected, x + offset[:, None, None], x)
    return shifted


def sharpen(images: torch.Tensor, factor: float) -> torch.Tensor:
    """torchvision's adjust_sharpness on float images [N, 3, H, W] in [0, 1]: blend with a smoothed copy
    (kernel 1 1 1 / 1 5 1 / 1 1 1, / 13), borders untouched. The 3×3 sum is done with shifted adds,
    2× faster on a CPU than a depthwise convolution."""
    rows = images[..., :-2] + images[..., 1:-1] + images[..., 2:]
    box = rows[..., :-2, :] + rows[..., 1:-1, :] + rows[..., 2:, :]
    inner = images[..., 1:-1, 1:-1]
    smooth = (box + 4.0 * inner) / 13.0
    out = images.clone()
    out[..., 1:-1, 1:-1] = (factor * inner + (1.0 - factor) * smooth).clamp_(0.0, 1.0)
    return out


def transform_faces(
    faces: torch.Tensor,
    train: bool,
    size: int = 160,
    invert_p: float = 0.1,
    sharpness_p: float = 0.2,
    sharpness_factor: float = 2.0,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """uint8 faces [B, T, 50, 50, 3] → normalised float [B, T, 3, size, size] (method §5).

    Resize (bilinear); training only: random invert and random sharpness, drawn per image; then
    ImageNet normalisation. Batched tensor work on whatever device `faces` is on.

    Same result as the spec's order, computed cheaply: bilinear weights sum to one, so resizing
    commutes with the per-channel affine steps (invert, normalise) and those run on the 50×50 images;
    the images drawn for sharpening (a clamped, resolution-dependent filter) are un-normalised,
    sharpened at full size and normalised again.
    """
    b, t, h, w, c = faces.shape
    images = faces.reshape(b * t, h, w, c).permute(0, 3, 1, 2).float().div_(255.0).contiguous()
    mean = torch.tensor(IMAGENET_MEAN, device=images.device).view(1, 3, 1, 1)
    std = torch.tensor(IMAGENET_STD, device=images.device).view(1, 3, 1, 1)
    sharpened = torch.zeros(images.shape[0], dtype=torch.bool, device=images.device)
    if train:
        draw = torch.rand(2, images.shape[0], device=images.device, generator=generator)
        invert = draw[0] < invert_p
        images = torch.where(invert[:, None, None, None], 1.0 - images, images)
        sharpened = draw[1] < sharpness_p
    out = F.interpolate((images - mean) / std, size=(size, size), mode="bilinear", align_corners=False)
    if sharpened.any():
        resized = out[sharpened] * std + mean  # back to [0, 1]: the filter clamps there
        out[sharpened] = (sharpen(resized, sharpness_factor) - mean) / std
    return out.reshape(b, t, c, size, size)
