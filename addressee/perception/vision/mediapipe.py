"""The built-in offline pose source for `pose.source=mediapipe`: MediaPipe Pose 0.10.14
(BlazePose, 33 landmarks; its model ships inside the wheel) → pixel-space COCO-18 poses [18, 3], the
contract of `read_openpose_json`, so that the rest of the preprocessing cannot tell the two apart.

MediaPipe Pose finds one person per pass. Two people are found by masking: a pass on the frame, the
found person's box (the extent of their visible landmarks plus a margin) covered with the frame's mean
colour, another pass — up to `max_people` passes, stopping at the first that finds nobody new.

MediaPipe places a nose and eyes on every person, one turned away included, and calls them visible: with
`face_rule="eyes"` (the default) a person's face keypoints (nose, eyes, ears) are reported only where
the face is turned to the camera (`face_seen`), so a person seen from behind is a missing face, not a
crop of hair. The body keypoints are kept either way.

MediaPipe is optional (`make mediapipe`, docs/preprocessing.md): it is imported only when a real estimator
is built.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import cv2
import numpy as np

from addressee.errors import AddresseeError
from addressee.perception.vision.keypoints import L_EAR, L_EYE, NOSE, R_EAR, R_EYE
from addressee.perception.vision.person_ids import PersonIds

#: For each COCO-18 keypoint, the two BlazePose landmarks whose midpoint it is (the same one twice for
#: all but the neck, which OpenPose has and BlazePose lacks). Left and right are the person's own, in
#: both: BlazePose's LEFT_SHOULDER (11) is COCO's LShoulder (5).
MEDIAPIPE_TO_COCO18 = np.array(
    [
        [0, 0],  # 0 nose ← NOSE
        [11, 12],  # 1 neck ← midpoint of LEFT_SHOULDER and RIGHT_SHOULDER
        [12, 12],  # 2 RShoulder ← RIGHT_SHOULDER
        [14, 14],  # 3 RElbow ← RIGHT_ELBOW
        [16, 16],  # 4 RWrist ← RIGHT_WRIST
        [11, 11],  # 5 LShoulder ← LEFT_SHOULDER
        [13, 13],  # 6 LElbow ← LEFT_ELBOW
        [15, 15],  # 7 LWrist ← LEFT_WRIST
        [24, 24],  # 8 RHip ← RIGHT_HIP
        [26, 26],  # 9 RKnee ← RIGHT_KNEE
        [28, 28],  # 10 RAnkle ← RIGHT_ANKLE
        [23, 23],  # 11 LHip ← LEFT_HIP
        [25, 25],  # 12 LKnee ← LEFT_KNEE
        [27, 27],  # 13 LAnkle ← LEFT_ANKLE
        [5, 5],  # 14 REye ← RIGHT_EYE
        [2, 2],  # 15 LEye ← LEFT_EYE
        [8, 8],  # 16 REar ← RIGHT_EAR
        [7, 7],  # 17 LEar ← LEFT_EAR
    ]
)
N_LANDMARKS = 33
#: BlazePose's nose and eyes: what `face_seen` looks at.
BLAZE_NOSE, BLAZE_LEFT_EYE, BLAZE_RIGHT_EYE = 0, 2, 5
#: COCO-18's face keypoints: blanked together when the face is not seen.
COCO18_FACE = [NOSE, R_EYE, L_EYE, R_EAR, L_EAR]
#: `face_rule`: "eyes" reports the face keypoints only where `face_seen`; "none" reports what MediaPipe says.
FACE_RULES = ("eyes", "none")
#: `finder`: "passes" (one person a pass of the legacy solution, found people masked) or "landmarker" (the
#: Tasks API's PoseLandmarker: every person in one pass, tracked from frame to frame; landmarker.py).
FINDERS = ("passes", "landmarker")
#: How often (in frames) the landmarker's masked search for someone it missed runs while it finds nobody.
SEARCH_EVERY = 4
#: The fewest COCO-18 keypoints a person the masked search finds must show (head and shoulders have 8).
SEARCH_MIN_KEYPOINTS = 6
SEARCH_APART = 0.5  # × the longer side of a found person's landmarks, on each side

#: One person per call: an RGB image [H, W, 3] → landmarks [33, 4] (x, y normalised to [0, 1], z, visibility)
#: or None when it finds nobody.
Detector = Callable[[np.ndarray], "np.ndarray | None"]


def quiet_protobuf() -> None:
    """Silence, for the process, the warning protobuf 4.25 gives on every call of MediaPipe 0.10.14 (it uses
    an API protobuf deprecates). Once, when a graph is made, not around each call: `warnings.catch_warnings`
    is not thread-safe, and MediaPipe runs on two threads at once (the pose worker beside the loop's Face
    Mesh; the masked search beside the landmarker)."""
    warnings.filterwarnings("ignore", message=r"SymbolDatabase\.GetPrototype", category=UserWarning)


def landmark_pixels(
    landmarks: np.ndarray, width: int, height: int, min_visibility: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Landmarks [33, 3 or 4] (x, y, (z), visibility) → pixel (x, y) [33, 2], visibility [33] and whether each
    landmark counts as detected: at least `min_visibility` (and above 0) and inside the image."""
    landmarks = np.asarray(landmarks, dtype=np.float32)
    xy = landmarks[:, :2] * np.array([width, height], dtype=np.float32)
    visibility = landmarks[:, -1]
    inside = (xy[:, 0] >= 0) & (xy[:, 0] < width) & (xy[:, 1] >= 0) & (xy[:, 1] < height)
    detected = inside & (visibility >= min_visibility) & (visibility > 0)
    return xy, visibility, detected


def face_seen(xy: np.ndarray, detected: np.ndarray) -> bool:
    """Whether a person's face is turned to the camera, from their landmarks' pixels [33, 2] and detections
    [33] (`landmark_pixels`): the nose and both eyes detected, and the person's left eye on the image's
    right of their right eye.

    Visibility alone cannot tell: on a person seen from behind MediaPipe still rates the nose and eyes
    ≈ 1.0 visible, but it mirrors the eyes (their left eye on the image's left), as it does the
    shoulders of a person turned away (docs/preprocessing.md, "Faces MediaPipe cannot see")."""
    if not detected[[BLAZE_NOSE, BLAZE_LEFT_EYE, BLAZE_RIGHT_EYE]].all():
        return False
    return bool(xy[BLAZE_LEFT_EYE, 0] > xy[BLAZE_RIGHT_EYE, 0])


def _check_face_rule(face_rule: str) -> None:
    if face_rule not in FACE_RULES:
        raise AddresseeError("pose.mediapipe.face_rule", f"is {face_rule!r}; expected eyes or none")


def landmarks_to_coco18(
    landmarks: np.ndarray, width: int, height: int, min_visibility: float = 0.5, face_rule: str = "eyes"
) -> np.ndarray:
    """One person's BlazePose landmarks → a pixel-space COCO-18 pose float32 [18, 3] (x, y, confidence).

    Confidence is BlazePose's visibility (the neck's: the smaller of the shoulders'); a keypoint whose
    landmark(s) are not detected (see `landmark_pixels`) is (0, 0, 0), as OpenPose writes a missed one.
    With `face_rule="eyes"` the face keypoints (`COCO18_FACE`) are all (0, 0, 0) unless `face_seen`:
    no nose, so no face crop (method §3.5)."""
    _check_face_rule(face_rule)
    xy, visibility, detected = landmark_pixels(landmarks, width, height, min_visibility)
    a, b = MEDIAPIPE_TO_COCO18.T
    pose = np.zeros((18, 3), dtype=np.float32)
    pose[:, :2] = (xy[a] + xy[b]) / 2
    pose[:, 2] = np.minimum(visibility[a], visibility[b])
    pose[~(detected[a] & detected[b])] = 0.0
    if face_rule == "eyes" and not face_seen(xy, detected):
        pose[COCO18_FACE] = 0.0
    return pose


def mask_box(points: np.ndarray, width: int, height: int, margin: float) -> tuple[int, int, int, int]:
    """The box `(x0, y0, x1, y1)` (exclusive ends) around pixel points, grown on every side by `margin` × its
    longer side, clipped to the image: what is covered before the next pass."""
    low, high = points.min(axis=0), points.max(axis=0)
    pad = margin * float((high - low).max())
    x0, y0 = np.floor(low - pad).astype(int)
    x1, y1 = np.ceil(high + pad).astype(int) + 1
    return max(x0, 0), max(y0, 0), min(x1, width), min(y1, height)


def _inside_any(point: np.ndarray, boxes: list[tuple[int, int, int, int]]) -> bool:
    return any(x0 <= point[0] < x1 and y0 <= point[1] < y1 for x0, y0, x1, y1 in boxes)


class MediaPipePose:
    """A frame (BGR) → every person found in it (up to `max_people`) as a pixel-space COCO-18 pose float32
    [18, 3], undetected keypoints (0, 0, 0): what `read_openpose_json` returns for an OpenPose frame.

    `face_rule` ("eyes" or "none"): see `landmarks_to_coco18`; it changes only the face keypoints
    reported, never who is found. After each call `ids` holds each returned person's id, the same for
    the same person from frame to frame (`person_ids.PersonIds`). `detector` replaces MediaPipe (tests);
    `frames`, `passes` and `seconds` count the work done, for the preprocessing report."""

    def __init__(
        self,
        max_people: int = 2,
        model_complexity: int = 1,
        min_detection_confidence: float = 0.5,
        min_visibility: float = 0.5,
        mask_margin: float = 0.15,
        face_rule: str = "eyes",
        finder: str = "passes",
        detector: Detector | None = None,
    ):
        if max_people < 1:
            raise AddresseeError("pose.mediapipe.max_people", f"is {max_people!r}; expected 1 or more")
        if finder not in FINDERS:
            raise AddresseeError("pose.mediapipe.finder", f"is {finder!r}; expected passes or landmarker")
        _check_face_rule(face_rule)  # before MediaPipe loads its graph
        self.landmarker = self.searcher = self.rechecker = None
        self.searched, self.search_found = SEARCH_EVERY - 1, False  # frames since the masked search; found?
        self.extents: list[np.ndarray] = []  # the people the landmarker found last, in pixels (see _landmarked)
        self.beside: ThreadPoolExecutor | None = None  # where the tracking search runs beside the landmarker
        if finder == "landmarker" and detector is None:  # several people a pass, tracked (landmarker.py)
            from addressee.paths import cache_dir
            from addressee.perception.vision.landmarker import MultiPoseLandmarker

            self.landmarker = MultiPoseLandmarker(cache_dir() / "mediapipe", max_people, min_detection_confidence)
            if max_people > 1:  # whom it misses beside others (its detector keeps one of two close): _search
                self.searcher = MultiPoseLandmarker(cache_dir() / "mediapipe", 1, min_detection_confidence)
                self.rechecker = MultiPoseLandmarker(cache_dir() / "mediapipe", 1, min_detection_confidence)
        elif detector is None:
            from addressee.perception.vision.blazepose import BlazePose

            detector = BlazePose(model_complexity, min_detection_confidence)
        self.detector: Detector | None = detector
        self.person_ids = PersonIds()  # `ids`: each returned person's id, stable across frames (person_ids.py)
        self.ids: list[int] = []
        self.max_people = max_people
        self.min_visibility = min_visibility
        self.mask_margin = mask_margin
        self.face_rule = face_rule
        self.frames = self.passes = 0
        self.seconds = 0.0

    def __call__(self, image_bgr: np.ndarray, time_ms: float | None = None) -> list[np.ndarray]:
        """`time_ms`: the frame's time in its video, for the landmarker's tracking (None: 80 ms after the
        previous frame); the passes finder looks at each frame alone."""
        start = time.perf_counter()
        image = cv2.cvtColor(image_bgr, cv2.COLOR_BGR2RGB)  # a copy: masking never touches the caller's frame
        poses = self._landmarked(image, time_ms) if self.landmarker is not None else self._passes(image)
        self.frames += 1
        self.ids = self.person_ids.assign(poses)
        self.seconds += time.perf_counter() - start
        return poses

    def _passes(self, image: np.ndarray) -> list[np.ndarray]:
        """One person a pass, each found person masked before the next."""
        height, width = image.shape[:2]
        fill = image.reshape(-1, 3).mean(axis=0)
        poses: list[np.ndarray] = []
        boxes: list[tuple[int, int, int, int]] = []
        while len(poses) < self.max_people:
            self.passes += 1
            assert self.detector is not None  # the passes finder's
            landmarks = self.detector(image)
            if landmarks is None:
                break
            xy, _, detected = landmark_pixels(landmarks, width, height, self.min_visibility)
            # nothing usable, or someone already masked found again (a part the margin left visible)
            if not detected.any() or _inside_any(xy[detected].mean(axis=0), boxes):
                break
            poses.append(landmarks_to_coco18(landmarks, width, height, self.min_visibility, self.face_rule))
            boxes.append(mask_box(xy[detected], width, height, self.mask_margin))
            x0, y0, x1, y1 = boxes[-1]
            image[y0:y1, x0:x1] = fill
        return poses

    def _landmarked(self, image: np.ndarray, time_ms: float | None) -> list[np.ndarray]:
        """Every person in one pass of the landmarker, a tracked person reported twice kept once, and whom
        the masked search finds beside them (`_search`). While the search tracks someone it runs beside the
        landmarker, on a second core (MediaPipe's graphs release the GIL), on the frame masked where the
        landmarker's people were one frame before; whom it finds is then checked against this frame's."""
        assert self.landmarker is not None
        height, width = image.shape[:2]
        last = self.landmarker.last_ms  # the frame before's time (None: a frame without one is 80 ms on)
        later = time_ms is None or last is None or time_ms > last
        beside = None
        if self.search_found and self.extents and later:
            if self.beside is None:
                self.beside = ThreadPoolExecutor(max_workers=1, thread_name_prefix="pose-search")
            beside = self.beside.submit(self._masked_search, image, time_ms, self.extents)
            self.searched = 0
        self.passes += 1
        poses: list[np.ndarray] = []
        boxes: list[tuple[int, int, int, int]] = []
        extents: list[np.ndarray] = []  # each found person's landmarks in pixels, for the masked search
        for landmarks in self.landmarker(image, time_ms):
            xy, _, detected = landmark_pixels(landmarks, width, height, self.min_visibility)
            # in its video mode PoseLandmarker can report a tracked person and a fresh detection of them
            if not detected.any() or _inside_any(xy[detected].mean(axis=0), boxes) or len(poses) == self.max_people:
                continue
            poses.append(landmarks_to_coco18(landmarks, width, height, self.min_visibility, self.face_rule))
            boxes.append(mask_box(xy[detected], width, height, 0.0))
            extents.append(xy[detected])
        self.extents = extents
        wanted = bool(poses) and len(poses) < self.max_people  # (nobody found: the detector finds nobody masked)
        if beside is None:
            return poses + self._search(image, time_ms, extents) if wanted else poses
        self.passes += 1
        more = self._new_people(beside.result(), extents, width, height) if wanted else []
        if wanted and not more:  # the landmarker took whom the search tracked (its detector switches between
            self.passes += 1  # two close people): a third landmarker looks, masked where the found are now
            more = self._new_people(
                self._masked_search(image, time_ms, extents, self.rechecker), extents, width, height
            )
        self.search_found = self.search_found and (wanted or not poses)  # everyone found: nobody left to track
        return poses + more

    def _search(self, image: np.ndarray, time_ms: float | None, found: list[np.ndarray]) -> list[np.ndarray]:
        """The landmarker's detector keeps one of two people whose regions overlap (two close-ups side by
        side): with fewer than `max_people` found, a second landmarker looks at the frame with those
        masked, as the passes finder does, and tracks whom it finds there. While it tracks nobody it
        looks every `SEARCH_EVERY` frames only, so one person alone costs little more."""
        self.searched += 1
        if not self.search_found and self.searched < SEARCH_EVERY:
            return []
        self.passes, self.searched = self.passes + 1, 0
        height, width = image.shape[:2]
        return self._new_people(self._masked_search(image, time_ms, found), found, width, height)

    def _masked_search(self, image: np.ndarray, time_ms: float | None, found: list[np.ndarray], searcher=None) -> list:
        """The search landmarker's people on the frame with `found` (pixel landmarks) covered."""
        searcher = searcher or self.searcher
        assert searcher is not None
        height, width = image.shape[:2]
        masked = image.copy()
        fill = image.reshape(-1, 3).mean(axis=0)
        for x0, y0, x1, y1 in [mask_box(xy, width, height, self.mask_margin) for xy in found]:
            masked[y0:y1, x0:x1] = fill
        return searcher(masked, time_ms)

    def _new_people(self, people: list[np.ndarray], found: list[np.ndarray], width: int, height: int) -> list:
        """Whom the search found that is nobody in `found`: not what the mask left of someone (the top of a head
        above its box), so centred outside everyone's box grown by SEARCH_APART, and seen enough."""
        near = [mask_box(xy, width, height, SEARCH_APART) for xy in found]
        more = []
        for landmarks in people:
            xy, _, detected = landmark_pixels(landmarks, width, height, self.min_visibility)
            if not detected.any() or _inside_any(xy[detected].mean(axis=0), near):
                continue
            pose = landmarks_to_coco18(landmarks, width, height, self.min_visibility, self.face_rule)
            if (pose[:, 2] > 0).sum() >= SEARCH_MIN_KEYPOINTS:
                more.append(pose)
        self.search_found = bool(more)
        return more[: self.max_people - len(found)]

    def close(self) -> None:
        """Free MediaPipe's graph (a test's fake detector has nothing to free)."""
        if self.landmarker is not None:
            self.landmarker.close()
        if self.beside is not None:
            self.beside.shutdown(wait=True)
        for searcher in (self.searcher, self.rechecker):
            if searcher is not None:
                searcher.close()
        close = getattr(self.detector, "close", None)
        if close is not None:
            close()
