"""COCO-18 keypoints (method §3.3): pixel ↔ normalised coordinates, and who is who (§3.4)."""

from __future__ import annotations

import numpy as np

#: COCO-18 keypoints per person, and the indices the face crop, the mouth's place and a person's bearing
#: use (method §3.3; right and left are the person's own).
N_KEYPOINTS = 18
NOSE, NECK = 0, 1
R_SHOULDER, L_SHOULDER = 2, 5
R_EYE, L_EYE = 14, 15
R_EAR, L_EAR = 16, 17


def normalise_keypoints(pose_px: np.ndarray, width: int, height: int) -> np.ndarray:
    """Pixel (x, y, conf) → OpenPose `--keypoint_scale 4` coordinates in [-1, 1]; undetected → (0, 0, 0)."""
    pose = np.asarray(pose_px, dtype=np.float32).copy()
    detected = pose[..., 2] > 0
    pose[..., 0] = pose[..., 0] * (2.0 / (width - 1)) - 1.0
    pose[..., 1] = pose[..., 1] * (2.0 / (height - 1)) - 1.0
    pose[~detected] = 0.0
    return pose


def pixel_keypoints(pose: np.ndarray, width: int, height: int) -> np.ndarray:
    """Inverse of `normalise_keypoints` (undetected keypoints stay (0, 0, 0))."""
    out = np.asarray(pose, dtype=np.float32).copy()
    detected = out[..., 2] > 0
    out[..., 0] = (out[..., 0] + 1.0) * ((width - 1) / 2.0)
    out[..., 1] = (out[..., 1] + 1.0) * ((height - 1) / 2.0)
    out[~detected] = 0.0
    return out


def order_people(people: list[np.ndarray]) -> list[np.ndarray]:
    """method §3.4: keep the two people with the highest mean confidence, ordered left to right by the
    mean x of their detected keypoints. Returns 0, 1 or 2 poses (person 1 = left first)."""
    scored = []
    for pose in people:
        detected = pose[:, 2] > 0
        if detected.any():
            scored.append((float(pose[:, 2].mean()), float(pose[detected, 0].mean()), pose))
    kept = sorted(scored, key=lambda s: -s[0])[:2]  # stable: ties keep detection order
    return [pose for _, _, pose in sorted(kept, key=lambda s: s[1])]
