"""Who speaks, from sight: each person's mouth opening frame by frame, and how much it moves.

- **Opening** (`MouthOpening`): one person's mouth in one frame, from the image and their COCO-18 pose, as
  the lip gap over the face's height — both vertical, so a head turning (yaw) or nodding (pitch) changes
  them alike and their ratio hardly moves; the mouth's width (landmarks 61–291) would shrink with every
  head turn and make a listener who looks around seem to talk. Two backends:
  - `"facemesh"` (the default, for real video): MediaPipe Face Mesh on a square head crop chosen from the
    pose and enlarged (Face Mesh finds small faces badly: none in a whole 640×480 frame with two people),
    inner-lip gap (landmarks 13–14) over the face's height (10–152). One tracking Face Mesh per side
    (`side`), which follows the face from frame to frame and is faster than detecting it afresh. None when
    Face Mesh finds no face.
  - `"pixels"` (no face model, for the synthetic corpus): the dark blob below the nose (the open mouth's
    inside is darker than lips and skin), located from the pose and scaled by the head's size: its mean
    height (area / width) over the head's height. A lightweight fallback: it assumes a dark mouth inside
    and a face seen from the front or side, which the synthetic renderer's cartoon faces satisfy and
    Face Mesh reads badly. On rendered synthetic frames (12 scenes, the talker's mouth following the
    speech envelope) Face Mesh found 28 % of the talkers' faces and 59 % of the listeners' (an open
    cartoon mouth loses the face), its openings correlating 0.26 with the mouth's; the pixels backend
    found every mouth, correlating 0.72 (0.89 within a scene, the median).
- **Speaking score** (`speaking_score`): the mouth's motion over a stretch, the standard deviation of the
  openings found there; a mouth held open or shut scores 0, a talking one its range of motion.
- **Streaming** (`MouthMotion`): each side's recent openings, their score over any stretch (the same
  value as `speaking_score` on the same openings), and in the mouth-only mode (no audio) whether each
  person is speaking now, with hysteresis; `segments` is its offline form.
"""

from __future__ import annotations

import time
import warnings
from collections import deque
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from addressee.errors import AddresseeError
from addressee.perception.keypoints import L_EAR, NECK, NOSE, R_EAR

BACKENDS = ("facemesh", "pixels")
R_EYE, L_EYE = 14, 15
R_SHOULDER, L_SHOULDER = 2, 5

#: The face's height (brow to chin) per unit of each distance the pose gives, for an adult face: ear to
#: ear ≈ 15 cm, eye to eye ≈ 6.5 cm, nose to neck (the shoulders' midpoint) ≈ the face's height,
#: shoulder to shoulder ≈ 38 cm (the fallback when the face keypoints give no size).
HEAD_PER_EAR_SPAN, HEAD_PER_EYE_SPAN, HEAD_PER_NOSE_NECK, HEAD_PER_SHOULDER_SPAN = 1.3, 3.0, 1.0, 0.5

#: Face Mesh landmarks: the inner lips' middles, and the face's top (brow) and chin.
UPPER_LIP, LOWER_LIP, FACE_TOP, CHIN = 13, 14, 10, 152

#: The speaking score (`speaking_score`) above which the mouth alone says "speaking", per backend.
#: pixels: measured on rendered synthetic frames (the mouth following the speech envelope), over 800 ms
#: windows a talker's score is ≥ 0.0128 in 95 % of them and a silent person's ≤ 0.0064 in 95 %.
#: facemesh: from the geometry of speech (a talking mouth's lip gap moves over ≈ 0–8 % of the face's
#: height, a closed mouth's landmarks jitter by a few tenths of a percent), not measured on real video.
SPEAKING_THRESHOLD = {"facemesh": 0.010, "pixels": 0.010}
#: Fewer valid openings than this in a stretch: no score (NaN).
MIN_FRAMES = 3


def head_size(pose_px: np.ndarray) -> float | None:
    """The face's height in pixels estimated from a pixel COCO-18 pose [18, 3]: the largest of the
    estimates from the ears' span, the eyes' span and nose to neck (each shrinks only when the head turns
    or nods, never grows), or from the shoulders' span when none of those is there; None without any."""
    detected = pose_px[:, 2] > 0

    def span(a: int, b: int) -> float:
        return float(np.linalg.norm(pose_px[a, :2] - pose_px[b, :2])) if detected[a] and detected[b] else 0.0

    size = max(
        HEAD_PER_EAR_SPAN * span(R_EAR, L_EAR),
        HEAD_PER_EYE_SPAN * span(R_EYE, L_EYE),
        HEAD_PER_NOSE_NECK * span(NOSE, NECK),
    )
    if size <= 0:
        size = HEAD_PER_SHOULDER_SPAN * span(R_SHOULDER, L_SHOULDER)
    return size if size > 0 else None


def head_crop_box(pose_px: np.ndarray, crop_scale: float) -> tuple[float, float, float] | None:
    """The square head crop `(x0, y0, side)` in pixels (it may reach outside the image): centred on the
    mean of the nose and eyes found, `crop_scale` × the head's size (`head_size`) on a side; None
    without a nose or an eye, or without a size."""
    detected = pose_px[:, 2] > 0
    face = [i for i in (NOSE, R_EYE, L_EYE) if detected[i]]
    size = head_size(pose_px)
    if not face or size is None:
        return None
    centre = pose_px[face, :2].mean(axis=0)
    side = crop_scale * size
    return float(centre[0] - side / 2), float(centre[1] - side / 2), float(side)


def crop_head(image: np.ndarray, box: tuple[float, float, float], size: int) -> np.ndarray:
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
    """Where the pixels backend looks for the mouth, in units of the head's size from the nose: the
    box spans ±`half_width` across the face's midline (the mean of the nose's and the eyes' x, which
    under a head turn stays on the mouth where the nose tip swings out) and from `top` to `bottom`
    below the nose; the mouth is expected `centre` below it. `dark` is the fraction of the box's median
    brightness (the largest of B, G, R: a saturated colour behind the head is not dark) under which a
    pixel is the mouth's inside."""

    half_width: float = 0.30
    top: float = -0.05
    bottom: float = 0.38
    centre: float = 0.15
    dark: float = 0.40


class MouthOpening:
    """One person's mouth opening in one frame: `opening = mouth(image_bgr, pose_px, side)`, the lip
    gap over the face's height (see the module docstring), or None when no mouth is found.

    `backend`: "facemesh" (MediaPipe Face Mesh on a head crop `crop_scale` × the head's size, resized to
    `crop_px`; `min_detection_confidence` for its face detector) or "pixels" (`box`: `MouthBox`).
    `side` names whose tracker the facemesh backend uses (one per person; the pixels backend ignores it).
    `found`, `missed` (facemesh: a head crop but no face in it; pixels: the mouth's place outside the
    image), `no_head` (a pose without nose or eyes for facemesh, without a nose for pixels, or without a
    head size) and `seconds` count the work done."""

    per_side = True  # callers pass the person's side (addressee.perception.speakers)

    def __init__(
        self,
        min_detection_confidence: float = 0.3,
        crop_scale: float = 2.0,
        backend: str = "facemesh",
        crop_px: int = 192,
        static_image_mode: bool = False,
        box: MouthBox | None = None,
    ):
        if backend not in BACKENDS:
            raise AddresseeError("speech.mouth.backend", f"is {backend!r}; expected facemesh or pixels")
        if not crop_scale > 0 or crop_px < 32:
            raise AddresseeError("speech.mouth", f"crop_scale {crop_scale!r} must be > 0 and crop_px {crop_px!r} ≥ 32")
        self.backend = backend
        self.min_detection_confidence = float(min_detection_confidence)
        self.crop_scale = float(crop_scale)
        self.crop_px = int(crop_px)
        self.static_image_mode = bool(static_image_mode)
        self.box = box or MouthBox()
        self._solution = _face_mesh_solution() if backend == "facemesh" else None
        self._meshes: dict[str | None, Any] = {}  # side → its Face Mesh
        self.found = self.missed = self.no_head = 0
        self.seconds = 0.0

    @property
    def calls(self) -> int:
        return self.found + self.missed + self.no_head

    @property
    def detection_rate(self) -> float:
        """The share of head crops in which a mouth was found (NaN before any)."""
        tried = self.found + self.missed
        return self.found / tried if tried else float("nan")

    def __call__(self, image_bgr: np.ndarray, pose_px: np.ndarray, side: str | None = None) -> float | None:
        pose = np.asarray(pose_px, dtype=np.float32)
        if pose.shape != (18, 3):
            raise AddresseeError("mouth pose", f"has shape {pose.shape}; expected a COCO-18 pose [18, 3]")
        start = time.perf_counter()
        try:
            if self.backend == "pixels":
                opening, head = self._pixels(image_bgr, pose)
            else:
                opening, head = self._facemesh(image_bgr, pose, side)
        finally:
            self.seconds += time.perf_counter() - start
        if not head:
            self.no_head += 1
        elif opening is None:
            self.missed += 1
        else:
            self.found += 1
        return opening

    # ------------------------------------------------------------------------------------ facemesh
    def _mesh(self, side: str | None):
        if side not in self._meshes:
            assert self._solution is not None
            self._meshes[side] = self._solution.FaceMesh(
                static_image_mode=self.static_image_mode,
                max_num_faces=1,
                refine_landmarks=False,
                min_detection_confidence=self.min_detection_confidence,
            )
        return self._meshes[side]

    def _facemesh(self, image_bgr: np.ndarray, pose: np.ndarray, side: str | None) -> tuple[float | None, bool]:
        box = head_crop_box(pose, self.crop_scale)
        if box is None:
            return None, False
        crop = cv2.cvtColor(crop_head(image_bgr, box, self.crop_px), cv2.COLOR_BGR2RGB)
        with warnings.catch_warnings():  # protobuf 4.25 warns on every call about an API MediaPipe 0.10.14 uses
            warnings.filterwarnings("ignore", message=r"SymbolDatabase\.GetPrototype", category=UserWarning)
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
        size = head_size(pose)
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
        if x1 - x0 < 3 or y1 - y0 < 3:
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


def speaking_score(openings: np.ndarray) -> float:
    """The mouth's motion over a stretch: the standard deviation of its openings [T] (NaN where none was
    found), NaN with fewer than `MIN_FRAMES` found. Order-free, so gaps and uneven frame times change
    nothing but the count. Above `SPEAKING_THRESHOLD[backend]`: speaking, by the mouth alone."""
    values = np.asarray(openings, dtype=np.float64).ravel()
    values = values[np.isfinite(values)]
    if len(values) < MIN_FRAMES:
        return float("nan")
    return float(values.std())


class MouthMotion:
    """Each side's recent mouth openings, streamed frame by frame: `push(side, time_ms, opening)` (NaN
    or None where no mouth was found), `score(side, start_ms, end_ms)` → (`speaking_score` of the
    openings at start_ms ≤ t ≤ end_ms, how many were found there), `forget(before_ms)`.

    Mouth-only mode (no audio): `speaking(side, time_ms)` says whether the person is speaking now, from the
    score over the last `window_ms`: it turns on at `threshold` (None: `SPEAKING_THRESHOLD[backend]`) and
    off under `off_ratio` × `threshold` (hysteresis: a mouth pausing between words keeps its turn), and
    off while the window holds too few openings to score. History older than `keep_ms` before the
    newest push is dropped on its own."""

    def __init__(
        self,
        window_ms: float = 800.0,
        threshold: float | None = None,
        off_ratio: float = 0.6,
        backend: str = "facemesh",
        keep_ms: float = 60_000.0,
    ):
        if backend not in BACKENDS:
            raise AddresseeError("speech.mouth.backend", f"is {backend!r}; expected facemesh or pixels")
        if not window_ms > 0:
            raise AddresseeError("speech.mouth.window_ms", f"is {window_ms!r}; expected a duration > 0")
        self.threshold = SPEAKING_THRESHOLD[backend] if threshold is None else float(threshold)
        if not self.threshold > 0 or not 0 < off_ratio <= 1:
            raise AddresseeError(
                "speech.mouth.threshold", f"is {self.threshold!r} (off_ratio {off_ratio!r}); expected > 0 (0–1]"
            )
        self.window_ms = float(window_ms)
        self.off_threshold = off_ratio * self.threshold
        self.keep_ms = float(keep_ms)
        self._history: dict[str, deque[tuple[float, float]]] = {}
        self._on: dict[str, bool] = {}

    def push(self, side: str, time_ms: float, opening: float | None) -> None:
        history = self._history.setdefault(side, deque())
        history.append((float(time_ms), float("nan") if opening is None else float(opening)))
        while history and history[0][0] < float(time_ms) - self.keep_ms:
            history.popleft()

    def history(self, side: str) -> tuple[np.ndarray, np.ndarray]:
        """The side's kept (times ms [T], openings [T]), for plots."""
        pairs = np.array(list(self._history.get(side, ())), dtype=np.float64).reshape(-1, 2)
        return pairs[:, 0], pairs[:, 1]

    def openings(self, side: str, start_ms: float, end_ms: float) -> np.ndarray:
        """[T] the side's openings at start_ms ≤ t ≤ end_ms (NaN where none was found)."""
        return np.array([v for t, v in self._history.get(side, ()) if start_ms <= t <= end_ms], dtype=np.float64)

    def score(self, side: str, start_ms: float, end_ms: float) -> tuple[float, int]:
        values = self.openings(side, start_ms, end_ms)
        return speaking_score(values), int(np.isfinite(values).sum())

    def speaking(self, side: str, time_ms: float) -> bool:
        score, _ = self.score(side, float(time_ms) - self.window_ms, float(time_ms))
        on = self._on.get(side, False)
        if not np.isfinite(score):
            on = False
        elif on:
            on = score >= self.off_threshold
        else:
            on = score >= self.threshold
        self._on[side] = on
        return on

    def forget(self, before_ms: float) -> None:
        for history in self._history.values():
            while history and history[0][0] < before_ms:
                history.popleft()


def segments(
    times_ms: np.ndarray,
    openings: np.ndarray,
    window_ms: float = 800.0,
    threshold: float | None = None,
    off_ratio: float = 0.6,
    backend: str = "facemesh",
) -> list[tuple[float, float]]:
    """One person's speaking stretches `(start_ms, end_ms)` by the mouth alone, from their openings [T]
    (NaN: not found) at `times_ms` [T]: `MouthMotion.speaking` run over them, so the same turns as the
    stream's. Each turn is dated at its deciding window's middle (`window_ms` / 2 before the frame that
    decided it): the score crosses the threshold when about half the window is speech. A stretch still
    on at the end closes at the last frame."""
    times = np.asarray(times_ms, dtype=np.float64).ravel()
    values = np.asarray(openings, dtype=np.float64).ravel()
    if times.shape != values.shape:
        raise AddresseeError("mouth segments", f"has {len(times)} times but {len(values)} openings")
    motion = MouthMotion(window_ms, threshold, off_ratio, backend, keep_ms=2 * window_ms)
    out: list[tuple[float, float]] = []
    start: float | None = None
    for t, v in zip(times, values, strict=True):
        motion.push("one", t, v)
        on = motion.speaking("one", t)
        if on and start is None:
            start = max(float(t) - window_ms / 2, float(times[0]))
        elif not on and start is not None:
            out.append((start, max(float(t) - window_ms / 2, start)))
            start = None
    if start is not None:
        out.append((start, float(times[-1])))
    return out
