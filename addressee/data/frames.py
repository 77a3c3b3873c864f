"""Per-frame preprocessing shared by every corpus: keypoint scaling, who is who, face crops (SPEC §3.3–3.5).

The synthetic corpus goes through these functions exactly as a recorded one does (issue 4).
"""

from __future__ import annotations

import cv2
import numpy as np

from addressee.data.store import FACE_SHAPE

# COCO-18 keypoint indices (SPEC §3.3).
NOSE, NECK = 0, 1
R_EAR, L_EAR = 16, 17
MIN_FACE_RADIUS_PX = 30.0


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
    """SPEC §3.4: keep the two people with the highest mean confidence, ordered left to right by the
    mean x of their detected keypoints. Returns 0, 1 or 2 poses (person 1 = left first)."""
    scored = []
    for pose in people:
        detected = pose[:, 2] > 0
        if detected.any():
            scored.append((float(pose[:, 2].mean()), float(pose[detected, 0].mean()), pose))
    kept = sorted(scored, key=lambda s: -s[0])[:2]  # stable: ties keep detection order
    return [pose for _, _, pose in sorted(kept, key=lambda s: s[1])]


def face_box(pose_px: np.ndarray, width: int, height: int) -> tuple[int, int, int] | None:
    """SPEC §3.5: the square face box `(x0, y0, side)` in pixels, or None when the nose is missing.

    radius = max(0.6·|nose−neck|, |nose−ear16|, |nose−ear17|, 30 px), each distance only where both
    points were detected; the box is shifted (not shrunk) to lie inside the image.
    """
    detected = pose_px[:, 2] > 0
    if not detected[NOSE]:
        return None
    nose = pose_px[NOSE, :2]
    radius = MIN_FACE_RADIUS_PX
    for index, factor in ((NECK, 0.6), (R_EAR, 1.0), (L_EAR, 1.0)):
        if detected[index]:
            radius = max(radius, factor * float(np.linalg.norm(nose - pose_px[index, :2])))
    side = min(int(round(2 * radius)), width, height)
    x0 = int(round(nose[0] - side / 2))
    y0 = int(round(nose[1] - side / 2))
    x0 = min(max(x0, 0), width - side)
    y0 = min(max(y0, 0), height - side)
    return x0, y0, side


def crop_face(image: np.ndarray, pose_px: np.ndarray) -> np.ndarray | None:
    """The speaker's face, uint8 [50, 50, 3] (bilinear), from an image [H, W, 3] and a pixel-space pose."""
    height, width = image.shape[:2]
    box = face_box(pose_px, width, height)
    if box is None:
        return None
    x0, y0, side = box
    crop = image[y0 : y0 + side, x0 : x0 + side]
    return cv2.resize(crop, FACE_SHAPE[1::-1], interpolation=cv2.INTER_LINEAR)
