"""Augmentation (SPEC §5): the offline flip on stored arrays, and the online, batched, on-device
transforms that turn uint8 50×50 crops and raw poses into what the network reads."""

from __future__ import annotations

import numpy as np
import pandas as pd
import torch
import torch.nn.functional as F

from addressee.data.store import SlotData
from addressee.labels import MIRRORED

# SPEC §5: a mirrored right shoulder is a left shoulder, and so on.
SWAPPED_KEYPOINTS = ((2, 5), (3, 6), (4, 7), (8, 11), (9, 12), (10, 13), (14, 15), (16, 17))
_PERMUTATION = np.arange(18)
for _a, _b in SWAPPED_KEYPOINTS:
    _PERMUTATION[_a], _PERMUTATION[_b] = _b, _a

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


# ----------------------------------------------------------------------------------------- offline flip


def flip_poses(poses: np.ndarray, swap_keypoints: bool = True) -> np.ndarray:
    """Mirror poses [..., 18, 3]: x → −x for detected keypoints; optionally swap left/right indices."""
    out = np.array(poses, dtype=np.float32, copy=True)
    detected = out[..., 2] > 0
    out[..., 0] = np.where(detected, -out[..., 0], out[..., 0])
    if swap_keypoints:
        out = out[..., _PERMUTATION, :]
    return out


def flip_faces(faces: np.ndarray) -> np.ndarray:
    """Mirror face crops [..., H, W, 3] horizontally."""
    return np.ascontiguousarray(faces[..., :, ::-1, :])


def add_flipped(slot: SlotData, swap_keypoints: bool = True) -> SlotData:
    """SPEC §5: append a mirrored copy of every LEFT/RIGHT sequence, label swapped, in the same slot.

    The copy gets new sequence and utterance ids (so its sequences vote among themselves, §8) and
    `flipped=True`. ROBOT and GROUP sequences are not flipped. A slot that already holds flipped
    copies is returned as it is.
    """
    frames = slot.frames
    if frames["flipped"].any():  # already augmented: flipping again would duplicate every copy
        return slot
    chosen = frames["addressee"].isin(["LEFT", "RIGHT"]).to_numpy()
    if not chosen.any():
        return slot
    copy = frames[chosen].copy()
    copy["addressee"] = copy["addressee"].map(MIRRORED).astype("string")
    copy["flipped"] = True
    copy["sequence"] = copy["sequence"] + (int(frames["sequence"].max()) + 1)
    _, utterance_index = np.unique(copy["utterance"].to_numpy(), return_inverse=True)
    copy["utterance"] = (int(frames["utterance"].max()) + 1 + utterance_index).astype(np.int32)
    return SlotData(
        slot.name,
        np.concatenate([slot.faces, flip_faces(slot.faces[chosen])]),
        np.concatenate([slot.poses, flip_poses(slot.poses[chosen], swap_keypoints)]),
        pd.concat([frames, copy], ignore_index=True),
    )


# ------------------------------------------------------------------------------- online, batched, on device


def shift_poses(poses: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
    """SPEC §5 pose shift on poses [B, T, 18, 3]: one offset per sequence, uniform in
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


def _sharpen(images: torch.Tensor, factor: float) -> torch.Tensor:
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
    """uint8 faces [B, T, 50, 50, 3] → normalised float [B, T, 3, size, size] (SPEC §5).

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
    sharpen = torch.zeros(images.shape[0], dtype=torch.bool, device=images.device)
    if train:
        draw = torch.rand(2, images.shape[0], device=images.device, generator=generator)
        invert = draw[0] < invert_p
        images = torch.where(invert[:, None, None, None], 1.0 - images, images)
        sharpen = draw[1] < sharpness_p
    out = F.interpolate((images - mean) / std, size=(size, size), mode="bilinear", align_corners=False)
    if sharpen.any():
        resized = out[sharpen] * std + mean  # back to [0, 1]: the filter clamps there
        out[sharpen] = (_sharpen(resized, sharpness_factor) - mean) / std
    return out.reshape(b, t, c, size, size)
