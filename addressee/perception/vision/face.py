"""The speaker's face crop from their pose (method §3.5)."""

from __future__ import annotations

import cv2
import numpy as np

from addressee.perception.vision.keypoints import L_EAR, NECK, NOSE, R_EAR

#: Side of the stored face crop in pixels (method §3.5: 50×50 RGB).
FACE_SIZE = 50
MIN_FACE_RADIUS_PX = 30.0


def face_box(pose_px: np.ndarray, width: int, height: int) -> tuple[int, int, int] | None:
    """method §3.5: the square face box `(x0, y0, side)` in pixels, or None when the nose is missing.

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
    """The face, uint8 [50, 50, 3] (bilinear, same channel order as `image`), from an image [H, W, 3] and
    a pixel-space pose; None without a nose."""
    height, width = image.shape[:2]
    box = face_box(pose_px, width, height)
    if box is None:
        return None
    x0, y0, side = box
    crop = image[y0 : y0 + side, x0 : x0 + side]
    return cv2.resize(crop, (FACE_SIZE, FACE_SIZE), interpolation=cv2.INTER_LINEAR)
