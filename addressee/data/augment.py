"""The offline augmentation of method §5: the horizontal flip of stored sequences, in the dataset.

The online augmentation (pose shift, invert, sharpness) is part of the model's input transform
(`addressee.models.transform`), applied in training mode only."""

from __future__ import annotations

import numpy as np
import pandas as pd

from addressee.data.store import SlotData
from addressee.labels import MIRRORED

# method §5: a mirrored right shoulder is a left shoulder, and so on.
SWAPPED_KEYPOINTS = ((2, 5), (3, 6), (4, 7), (8, 11), (9, 12), (10, 13), (14, 15), (16, 17))
_PERMUTATION = np.arange(18)
for _a, _b in SWAPPED_KEYPOINTS:
    _PERMUTATION[_a], _PERMUTATION[_b] = _b, _a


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
    """method §5: append a mirrored copy of every LEFT/RIGHT sequence, label swapped, in the same slot.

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
