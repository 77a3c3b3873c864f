"""Who speaks, from sight, one frame at a time: each person's mouth opening (how much it moves over time is
`mouth_motion`).

`MouthOpening` measures one person's mouth in one frame, from the image and their COCO-18 pose, as the lip
gap over the face's height — both vertical, so the face turning (yaw) or nodding (pitch) changes them
alike and their ratio hardly moves; the mouth's width (landmarks 61–291) would shrink with every turn of
the face and make a listener who looks around seem to talk. Two backends:

- `"facemesh"` (the default, for real video): MediaPipe Face Mesh on a square face region chosen from the
  pose and enlarged (Face Mesh finds small faces badly: none in a whole 640×480 frame with two people),
  inner-lip gap (landmarks 13–14) over the face's height (10–152). One tracking Face Mesh per side
  (`side`), which follows the face from frame to frame and is faster than detecting it afresh. None when
  Face Mesh finds no face.
- `"pixels"` (no face model, for the synthetic corpus): the dark blob below the nose (the open mouth's
  inside is darker than lips and skin), located from the pose and scaled by the face's height: its mean
  height (area / width) over the face's height. A lightweight fallback: it assumes a dark mouth inside
  and a face seen from the front or side, which the synthetic renderer's cartoon faces satisfy and
  Face Mesh reads badly. On rendered synthetic frames (12 scenes, the talker's mouth following the
  speech envelope) Face Mesh found 28 % of the talkers' faces and 59 % of the listeners' (an open
  cartoon mouth loses the face), its openings correlating 0.26 with the mouth's; the pixels backend
  found every mouth, correlating 0.72 (0.89 within a scene, the median).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from addressee.errors import AddresseeError
from addressee.perception.vision.keypoints import L_EAR, L_EYE, L_SHOULDER, NECK, NOSE, R_EAR, R_EYE, R_SHOULDER
from addressee.perception.vision.mediapipe import quiet_protobuf

BACKENDS = ("facemesh", "pixels")

#: The face's height (brow to chin) per unit of each distance the pose gives, for an adult face: ear to
#: ear ≈ 15 cm, eye to eye ≈ 6.5 cm, nose to neck (the shoulders' midpoint) ≈ the face's height,
#: shoulder to shoulder ≈ 38 cm (the fallback when the face keypoints give no size).
FACE_PER_EAR_SPAN, FACE_PER_EYE_SPAN, FACE_PER_NOSE_NECK, FACE_PER_SHOULDER_SPAN = 1.3, 3.0, 1.0, 0.5

#: Face Mesh landmarks: the inner lips' middles, and the face's top (brow) and chin.
UPPER_LIP, LOWER_LIP, FACE_TOP, CHIN = 13, 14, 10, 152
#: Face Mesh's input, pixels a side (its landmark model takes 192×192): the face region is resized to it.
FACE_MESH_INPUT_PX = 192
#: The smallest resized face region accepted, pixels a side: at the default crop_scale the face fills half
#: of it, 16 px high, an open mouth's lip gap about one pixel; smaller, the landmarks measure nothing.
MIN_REGION_PX = 32
#: The pixels backend's mouth box must be at least this many pixels each way (a 3×3 box is the least
#: in which a dark blob has an inside and an edge); smaller, the mouth's place is outside the image.
MIN_BOX_PX = 3


def face_height(pose_px: np.ndarray) -> float | None:
    """The face's height in pixels estimated from a pixel COCO-18 pose [18, 3]: the largest of the
    estimates from the ears' span, the eyes' span and nose to neck (each shrinks only when the face turns
    or nods, never grows), or from the shoulders' span when none of those is there; None without any."""
    detected = pose_px[:, 2] > 0

    def span(a: int, b: int) -> float:
        return float(np.linalg.norm(pose_px[a, :2] - pose_px[b, :2])) if detected[a] and detected[b] else 0.0

    size = max(
        FACE_PER_EAR_SPAN * span(R_EAR, L_EAR),
        FACE_PER_EYE_SPAN * span(R_EYE, L_EYE),
        FACE_PER_NOSE_NECK * span(NOSE, NECK),
    )
    if size <= 0:
        size = FACE_PER_SHOULDER_SPAN * span(R_SHOULDER, L_SHOULDER)
    return size if size > 0 else None


def face_region_box(pose_px: np.ndarray, crop_scale: float) -> tuple[float, float, float] | None:
    """The square face region `(x0, y0, side)` in pixels (it may reach outside the image): centred on the
    mean of the nose and eyes found, `crop_scale` × the face's height (`face_height`) on a side; None
    without a nose or an eye, or without a height."""
    detected = pose_px[:, 2] > 0
    face = [i for i in (NOSE, R_EYE, L_EYE) if detected[i]]
    size = face_height(pose_px)
    if not face or size is None:
        return None
    centre = pose_px[face, :2].mean(axis=0)
    side = crop_scale * size
    return float(centre[0] - side / 2), float(centre[1] - side / 2), float(side)


def crop_region(image: np.ndarray, box: tuple[float, float, float], size: int) -> np.ndarray:
    """The square `box` of `image` resized to `size`×`size` (bilinear; the image's edge pixels repeated
    where the box reaches outside it)."""
    x0, y0, side = box
    scale = size / side
    affine = np.array([[scale, 0.0, -x0 * scale], [0.0, scale, -y0 * scale]], dtype=np.float64)
    return cv2.warpAffine(image, affine, (size, size), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def _face_mesh_solution():
    """MediaPipe's legacy `solutions.face_mesh` module, or the one-line error that says how to install it."""
    try:
        from mediapipe.python.solutions import face_mesh
    except ImportError:
        raise AddresseeError(
            "speech.mouth.backend",
            "is 'facemesh' but MediaPipe is not installed; run `make mediapipe` (docs/preprocessing.md) or use "
            "backend=pixels",
        ) from None
    return face_mesh


@dataclass(frozen=True)
class MouthBox:
    """Where the pixels backend looks for the mouth, in units of the face's height from the nose: the
    box spans ±`half_width` across the face's midline (the mean of the nose's and the eyes' x, which
    when the face turns stays on the mouth where the nose tip swings out) and from `top` to `bottom`
    below the nose; the mouth is expected `centre` below it. `dark` is the fraction of the box's median
    brightness (the largest of B, G, R: a saturated colour behind the person is not dark) under which a
    pixel is the mouth's inside."""

    half_width: float = 0.30
    top: float = -0.05
    bottom: float = 0.38
    centre: float = 0.15
    dark: float = 0.40


class MouthOpening:
    """One person's mouth opening in one frame: `opening = mouth(image_bgr, pose_px, side)`, the lip
    gap over the face's height (see the module docstring), or None when no mouth is found.

    `backend`: "facemesh" (MediaPipe Face Mesh on a face region `crop_scale` × the face's height, resized
    to `crop_px`; `min_detection_confidence` for its face detector) or "pixels" (`box`: `MouthBox`).
    `side` names whose tracker the facemesh backend uses (one per person; the pixels backend ignores it).
    `found`, `missed` (facemesh: a face region but no face in it; pixels: the mouth's place outside the
    image), `no_face_keypoints` (a pose without nose or eyes for facemesh, without a nose for pixels, or
    without a face height) and `seconds` count the work done."""

    per_side = True  # callers pass the person's side (addressee.perception.who_speaks.tracker)

    def __init__(
        self,
        min_detection_confidence: float = 0.3,
        crop_scale: float = 2.0,
        backend: str = "facemesh",
        crop_px: int = FACE_MESH_INPUT_PX,
        static_image_mode: bool = False,
        box: MouthBox | None = None,
    ):
        if backend not in BACKENDS:
            raise AddresseeError("speech.mouth.backend", f"is {backend!r}; expected facemesh or pixels")
        if not crop_scale > 0 or crop_px < MIN_REGION_PX:
            raise AddresseeError(
                "speech.mouth", f"crop_scale {crop_scale!r} must be > 0 and crop_px {crop_px!r} ≥ {MIN_REGION_PX}"
            )
        self.backend = backend
        self.min_detection_confidence = float(min_detection_confidence)
        self.crop_scale = float(crop_scale)
        self.crop_px = int(crop_px)
        self.static_image_mode = bool(static_image_mode)
        self.box = box or MouthBox()
        self._solution = _face_mesh_solution() if backend == "facemesh" else None
        self._meshes: dict[str | None, Any] = {}  # side → its Face Mesh
        self.found = self.missed = self.no_face_keypoints = 0
        self.seconds = 0.0

    @property
    def calls(self) -> int:
        return self.found + self.missed + self.no_face_keypoints

    @property
    def detection_rate(self) -> float:
        """The share of face regions in which a mouth was found (NaN before any)."""
        tried = self.found + self.missed
        return self.found / tried if tried else float("nan")

    def __call__(self, image_bgr: np.ndarray, pose_px: np.ndarray, side: str | None = None) -> float | None:
        pose = np.asarray(pose_px, dtype=np.float32)
        if pose.shape != (18, 3):
            raise AddresseeError("mouth pose", f"has shape {pose.shape}; expected a COCO-18 pose [18, 3]")
        start = time.perf_counter()
        try:
            if self.backend == "pixels":
                opening, placed = self._pixels(image_bgr, pose)
            else:
                opening, placed = self._facemesh(image_bgr, pose, side)
        finally:
            self.seconds += time.perf_counter() - start
        if not placed:
            self.no_face_keypoints += 1
        elif opening is None:
            self.missed += 1
        else:
            self.found += 1
        return opening

    # ------------------------------------------------------------------------------------ facemesh
    def _mesh(self, side: str | None):
        if side not in self._meshes:
            assert self._solution is not None
            quiet_protobuf()
            self._meshes[side] = self._solution.FaceMesh(
                static_image_mode=self.static_image_mode,
                max_num_faces=1,
                refine_landmarks=False,
                min_detection_confidence=self.min_detection_confidence,
            )
        return self._meshes[side]

    def _facemesh(self, image_bgr: np.ndarray, pose: np.ndarray, side: str | None) -> tuple[float | None, bool]:
        box = face_region_box(pose, self.crop_scale)
        if box is None:
            return None, False
        crop = cv2.cvtColor(crop_region(image_bgr, box, self.crop_px), cv2.COLOR_BGR2RGB)
        result = self._mesh(side).process(crop)
        if not result.multi_face_landmarks:
            return None, True
        marks = result.multi_face_landmarks[0].landmark
        xy = np.array([[marks[i].x, marks[i].y] for i in (UPPER_LIP, LOWER_LIP, FACE_TOP, CHIN)])
        height = float(np.linalg.norm(xy[2] - xy[3]))
        if height <= 0:
            return None, True
        return float(np.linalg.norm(xy[0] - xy[1])) / height, True

    # ------------------------------------------------------------------------------------ pixels
    def _pixels(self, image_bgr: np.ndarray, pose: np.ndarray) -> tuple[float | None, bool]:
        detected = pose[:, 2] > 0
        size = face_height(pose)
        if not detected[NOSE] or size is None:
            return None, False
        b = self.box
        nose_x, nose_y = float(pose[NOSE, 0]), float(pose[NOSE, 1])
        eyes = [float(pose[i, 0]) for i in (R_EYE, L_EYE) if detected[i]]
        mid_x = (nose_x + float(np.mean(eyes))) / 2 if eyes else nose_x
        height, width = image_bgr.shape[:2]
        x0 = max(int(round(mid_x - b.half_width * size)), 0)
        x1 = min(int(round(mid_x + b.half_width * size)) + 1, width)
        y0 = max(int(round(nose_y + b.top * size)), 0)
        y1 = min(int(round(nose_y + b.bottom * size)) + 1, height)
        if x1 - x0 < MIN_BOX_PX or y1 - y0 < MIN_BOX_PX:
            return None, True  # the mouth's place is outside the image
        value = image_bgr[y0:y1, x0:x1].max(axis=2).astype(np.float32)
        dark = (value < b.dark * float(np.median(value))).astype(np.uint8)
        count, _, stats, centres = cv2.connectedComponentsWithStats(dark, connectivity=8)
        if count <= 1:
            return 0.0, True  # nothing dark: a closed mouth
        stats, centres = stats[1:], centres[1:]
        distance = np.hypot(centres[:, 0] - (mid_x - x0), centres[:, 1] - (nose_y + b.centre * size - y0))
        left, right = stats[:, cv2.CC_STAT_LEFT], stats[:, cv2.CC_STAT_LEFT] + stats[:, cv2.CC_STAT_WIDTH]
        bottom = stats[:, cv2.CC_STAT_TOP] + stats[:, cv2.CC_STAT_HEIGHT]
        # a blob running out of the box's sides or bottom is hair, a collar or the background: the mouth
        # is the nearest blob inside the box, or the nearest of all when every one runs out
        outside = (left == 0) | (right == dark.shape[1]) | (bottom == dark.shape[0])
        best = int(np.argmin(distance + np.where(outside, 1e6, 0.0)))
        return float(stats[best, cv2.CC_STAT_AREA]) / float(stats[best, cv2.CC_STAT_WIDTH]) / size, True

    def reset(self) -> None:
        """Forget the tracked faces (a new video)."""
        self.close()

    def close(self) -> None:
        """Free Face Mesh's graphs."""
        for mesh in self._meshes.values():
            mesh.close()
        self._meshes.clear()
