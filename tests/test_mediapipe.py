"""The MediaPipe pose source: the BlazePose → COCO-18 mapping, the face rule (no face keypoints on a person
seen from behind), the two-people masking, the pipeline with `pose.source=mediapipe` (a fake estimator),
the missing-install error and the real MediaPipe's contract."""

from __future__ import annotations

import hashlib
import shutil
import sys
import threading

import cv2
import numpy as np
import pandas as pd
import pytest

from addressee.config import compose
from addressee.data.store import SequenceStore
from addressee.data.synthetic import SyntheticConfig
from addressee.data.synthetic.raw import write_raw_corpus
from addressee.errors import AddresseeError
from addressee.perception.vision.face import crop_face
from addressee.perception.vision.frame import MISSING_FACE, speaker_frame
from addressee.perception.vision.mediapipe import COCO18_FACE, MEDIAPIPE_TO_COCO18, MediaPipePose, landmarks_to_coco18
from addressee.perception.vision.openpose import read_openpose_json
from addressee.perception.vision.video import VideoReader
from addressee.preprocess import pipeline
from addressee.preprocess import slot as preprocess_slot

W, H = 640, 480
COCO18 = [
    "nose", "neck", "right_shoulder", "right_elbow", "right_wrist", "left_shoulder", "left_elbow", "left_wrist",
    "right_hip", "right_knee", "right_ankle", "left_hip", "left_knee", "left_ankle", "right_eye", "left_eye",
    "right_ear", "left_ear",
]  # fmt: skip
BLAZEPOSE = {"nose": 0, "left_eye": 2, "right_eye": 5, "left_ear": 7, "right_ear": 8, "left_shoulder": 11}
BLAZEPOSE |= {"right_shoulder": 12, "left_elbow": 13, "right_elbow": 14, "left_wrist": 15, "right_wrist": 16}
BLAZEPOSE |= {"left_hip": 23, "right_hip": 24, "left_knee": 25, "right_knee": 26, "left_ankle": 27, "right_ankle": 28}


#: BlazePose's left/right landmark pairs (left first): eyes (inner, centre, outer), ears, mouth, then the body.
LEFT_RIGHT = [(1, 4), (2, 5), (3, 6), (7, 8), (9, 10), *((k, k + 1) for k in range(11, 33, 2))]
BODY = np.delete(np.arange(18), COCO18_FACE)


def person(x0: float, y0: float, x1: float, y1: float, visibility: float = 0.9) -> np.ndarray:
    """33 landmarks [33, 4] spread over the normalised box (x0, y0)–(x1, y1), all equally visible, facing
    the camera: each left landmark on the image's right of its right one (the grid runs right to left)."""
    u, v = np.meshgrid(np.linspace(1, 0, 11), np.linspace(0, 1, 3))
    landmarks = np.zeros((33, 4), dtype=np.float32)
    landmarks[:, 0] = x0 + u.ravel() * (x1 - x0)
    landmarks[:, 1] = y0 + v.ravel() * (y1 - y0)
    landmarks[:, 3] = visibility
    return landmarks


# --- the mapping ---------------------------------------------------------------------------------------------


def test_mapping_names_match_blazeposes_landmarks():
    for coco, (a, b) in zip(COCO18, MEDIAPIPE_TO_COCO18, strict=True):
        if coco == "neck":
            assert {a, b} == {BLAZEPOSE["left_shoulder"], BLAZEPOSE["right_shoulder"]}
        else:
            assert a == b == BLAZEPOSE[coco], coco


def test_mapping_matches_mediapipes_own_enum():
    from mediapipe.python.solutions import pose as solutions  # installed by `make test`: missing is a failure

    for coco, (a, _) in zip(COCO18, MEDIAPIPE_TO_COCO18, strict=True):
        if coco != "neck":
            assert solutions.PoseLandmark(int(a)).name == coco.upper()


def test_pixels_neck_and_sides():
    landmarks = person(0.2, 0.1, 0.6, 0.9)
    landmarks[11, :2], landmarks[11, 3] = (0.55, 0.4), 0.8  # the person's left shoulder: image right, facing us
    landmarks[12, :2], landmarks[12, 3] = (0.35, 0.42), 0.7
    pose = landmarks_to_coco18(landmarks, W, H)
    assert pose.dtype == np.float32 and pose.shape == (18, 3)
    np.testing.assert_allclose(pose[5], [0.55 * W, 0.4 * H, 0.8], rtol=1e-6)  # LShoulder
    np.testing.assert_allclose(pose[2], [0.35 * W, 0.42 * H, 0.7], rtol=1e-6)  # RShoulder
    np.testing.assert_allclose(pose[1], [0.45 * W, 0.41 * H, 0.7], rtol=1e-6)  # neck: midpoint, the smaller one
    np.testing.assert_allclose(pose[0, :2], landmarks[0, :2] * [W, H], rtol=1e-6)
    assert pose[15, 0] == pytest.approx(landmarks[2, 0] * W) and pose[14, 0] == pytest.approx(landmarks[5, 0] * W)


def test_three_columns_without_z_are_accepted():
    landmarks = person(0.2, 0.1, 0.6, 0.9)
    np.testing.assert_array_equal(
        landmarks_to_coco18(landmarks[:, [0, 1, 3]], W, H), landmarks_to_coco18(landmarks, W, H)
    )


def test_low_visibility_is_undetected_like_openpose():
    landmarks = person(0.2, 0.1, 0.6, 0.9)
    landmarks[0, 3] = 0.49  # nose
    landmarks[12, 3] = 0.3  # right shoulder: the neck goes with it
    landmarks[7, 3] = 0.5  # left ear, exactly at the threshold: kept
    pose = landmarks_to_coco18(landmarks, W, H, min_visibility=0.5, face_rule="none")  # without the nose the rule
    assert (pose[[0, 1, 2]] == 0).all() and pose[17, 2] == pytest.approx(0.5) and pose[5, 2] > 0  # drops the ears
    assert (landmarks_to_coco18(landmarks, W, H, min_visibility=0.2)[[0, 1, 2], 2] > 0).all()
    landmarks[:, 3] = 0.0
    assert (landmarks_to_coco18(landmarks, W, H, min_visibility=0.0) == 0).all()  # visibility 0 is never a detection


@pytest.mark.parametrize(("index", "x", "y"), [(0, -0.01, 0.5), (0, 1.0, 0.5), (0, 0.5, 1.02), (11, 0.5, -0.2)])
def test_outside_the_image_is_undetected(index, x, y):
    landmarks = person(0.2, 0.1, 0.6, 0.9)
    landmarks[index, :2] = x, y
    pose = landmarks_to_coco18(landmarks, W, H)
    undetected = COCO18_FACE if index == 0 else [1, 5]  # no nose, no face (the rule); no shoulder, no neck
    assert (pose[undetected] == 0).all() and (np.delete(pose, undetected, axis=0)[:, 2] > 0).all()


# --- two people: masking, with a fake detector ---------------------------------------------------------------

COLOURS = [(255, 0, 0), (0, 255, 0)]  # RGB: one pure colour per fake person


def two_people_frame() -> np.ndarray:
    """A BGR frame with two 'people': a red and a green block on black."""
    image = np.zeros((H, W, 3), dtype=np.uint8)
    image[100:400, 60:260] = COLOURS[0][::-1]
    image[80:420, 380:600] = COLOURS[1][::-1]
    return image


def colour_detector(image_rgb: np.ndarray) -> np.ndarray | None:
    """Finds the largest block of a pure colour still visible: one person per call, like MediaPipe."""
    best = None
    for colour in COLOURS:
        ys, xs = np.nonzero((image_rgb == colour).all(axis=2))
        if len(xs) and (best is None or len(xs) > best[0]):
            best = (len(xs), xs, ys)
    if best is None:
        return None
    _, xs, ys = best
    return person(xs.min() / W, ys.min() / H, xs.max() / W, ys.max() / H)


def test_two_people_are_found_by_masking():
    estimator = MediaPipePose(detector=colour_detector)
    frame = two_people_frame()
    people = estimator(frame)
    assert len(people) == 2 and estimator.passes == 2 and estimator.frames == 1
    boxes = [(60, 100, 260, 400), (380, 80, 600, 420)]
    found = sorted(people, key=lambda p: p[1, 0])
    for pose, (x0, y0, x1, y1) in zip(found, boxes, strict=True):
        assert (pose[:, 2] > 0).all()
        assert (x0 <= pose[:, 0]).all() and (pose[:, 0] < x1).all()
        assert (y0 <= pose[:, 1]).all() and (pose[:, 1] < y1).all()
    np.testing.assert_array_equal(frame, two_people_frame())  # the caller's frame is not masked


def test_nobody_found_is_an_empty_list_after_one_pass():
    estimator = MediaPipePose(detector=colour_detector)
    assert estimator(np.zeros((H, W, 3), dtype=np.uint8)) == [] and estimator.passes == 1


def test_the_same_person_is_never_found_twice():
    stubborn = MediaPipePose(detector=lambda image: person(0.1, 0.2, 0.4, 0.9))  # ignores the mask
    assert len(stubborn(two_people_frame())) == 1 and stubborn.passes == 2


def test_max_people_and_unusable_detections():
    one = MediaPipePose(max_people=1, detector=colour_detector)
    assert len(one(two_people_frame())) == 1 and one.passes == 1
    faint = MediaPipePose(detector=lambda image: person(0.1, 0.2, 0.4, 0.9, visibility=0.2))
    assert faint(two_people_frame()) == []
    with pytest.raises(AddresseeError, match="max_people: is 0"):
        MediaPipePose(max_people=0, detector=colour_detector)


# --- the face rule: no face keypoints where MediaPipe cannot see a face ---------------------------------------


def turned_away(landmarks: np.ndarray) -> np.ndarray:
    """The same person as MediaPipe reports them seen from behind (measured on real footage,
    docs/preprocessing.md): every landmark still ≈ 1.0 visible, the nose on the back of the skull, but left
    and right mirrored: their left eye (and shoulder) on the image's left."""
    away = landmarks.copy()
    for left, right in LEFT_RIGHT:
        away[[left, right], 0] = landmarks[[right, left], 0]
    return away


def test_a_person_seen_from_behind_has_no_face_keypoints_but_keeps_their_body():
    away = turned_away(person(0.2, 0.1, 0.6, 0.9, visibility=0.99))
    pose = landmarks_to_coco18(away, W, H)
    assert (pose[COCO18_FACE] == 0).all()
    plain = landmarks_to_coco18(away, W, H, face_rule="none")
    assert (plain[:, 2] > 0).all()  # MediaPipe's own report: a nose and eyes, all visible
    np.testing.assert_array_equal(pose[BODY], plain[BODY])
    image = np.zeros((H, W, 3), dtype=np.uint8)
    assert crop_face(image, pose) is None and crop_face(image, plain) is not None


def test_a_face_turned_to_the_camera_is_kept():
    landmarks = person(0.2, 0.1, 0.6, 0.9)
    pose = landmarks_to_coco18(landmarks, W, H)
    np.testing.assert_array_equal(pose, landmarks_to_coco18(landmarks, W, H, face_rule="none"))
    np.testing.assert_allclose(pose[0], [landmarks[0, 0] * W, landmarks[0, 1] * H, 0.9], rtol=1e-6)
    assert (pose[COCO18_FACE, 2] > 0).all()


@pytest.mark.parametrize(
    ("landmark", "column", "value"),
    [(2, 3, 0.3), (5, 3, 0.49), (0, 3, 0.2), (5, 0, 1.01)],  # an eye or the nose too faint; an eye off the image
    ids=["faint-left-eye", "faint-right-eye", "faint-nose", "eye-outside"],
)
def test_a_face_without_its_nose_and_both_eyes_has_no_face_keypoints(landmark, column, value):
    landmarks = person(0.2, 0.1, 0.6, 0.9)
    landmarks[landmark, column] = value
    pose = landmarks_to_coco18(landmarks, W, H)
    assert (pose[COCO18_FACE] == 0).all() and (pose[BODY, 2] > 0).all()
    plain = landmarks_to_coco18(landmarks, W, H, face_rule="none")  # only the missed landmark's keypoint
    coco = {0: 0, 2: 15, 5: 14}[landmark]
    assert plain[coco, 2] == 0 and (np.delete(plain, coco, axis=0)[:, 2] > 0).all()


def test_eyes_one_above_the_other_are_not_a_face():
    landmarks = person(0.2, 0.1, 0.6, 0.9)
    landmarks[2, 0] = landmarks[5, 0]  # no left-right order: a face in profile or seen from behind
    assert (landmarks_to_coco18(landmarks, W, H)[COCO18_FACE] == 0).all()
    landmarks[2, 0] += 1 / W  # one pixel in the facing order
    assert (landmarks_to_coco18(landmarks, W, H)[COCO18_FACE, 2] > 0).all()


def test_face_rule_none_gives_mediapipes_face_back():
    away = turned_away(person(0.2, 0.1, 0.6, 0.9))
    pose = landmarks_to_coco18(away, W, H, face_rule="none")
    a = MEDIAPIPE_TO_COCO18[:, 0]
    np.testing.assert_allclose(pose[COCO18_FACE, :2], away[a[COCO18_FACE], :2] * [W, H], rtol=1e-6)
    np.testing.assert_allclose(pose[COCO18_FACE, 2], 0.9, rtol=1e-6)
    assert pose[15, 0] < pose[14, 0]  # the mirrored eyes, as MediaPipe placed them


def test_the_estimator_reports_a_person_seen_from_behind_as_a_missing_face():
    def detector(image_rgb):  # the colour detector, the person on the image's right seen from behind
        landmarks = colour_detector(image_rgb)
        if landmarks is not None and landmarks[:, 0].mean() > 0.5:
            return turned_away(landmarks)
        return landmarks

    frame = two_people_frame()
    people = MediaPipePose(detector=detector)(frame)
    left, right = speaker_frame(frame, people, 0), speaker_frame(frame, people, 1)
    assert left.face is not None and right.reason == MISSING_FACE
    plain = MediaPipePose(face_rule="none", detector=detector)(frame)
    assert speaker_frame(frame, plain, 1).face is not None
    for ruled, unruled in zip(people, plain, strict=True):
        np.testing.assert_array_equal(ruled[BODY], unruled[BODY])


def test_an_unknown_face_rule_is_one_line():
    with pytest.raises(AddresseeError, match=r"^pose.mediapipe.face_rule: is 'nose'; expected eyes or none$"):
        MediaPipePose(face_rule="nose", detector=colour_detector)
    with pytest.raises(AddresseeError, match="face_rule: is 'off'"):
        landmarks_to_coco18(person(0.2, 0.1, 0.6, 0.9), W, H, face_rule="off")


def test_missing_mediapipe_is_one_clear_line(monkeypatch):
    for name in ["mediapipe", *(m for m in sys.modules if m.startswith("mediapipe."))]:
        monkeypatch.setitem(sys.modules, name, None)  # importing it (or any of it, even if imported) now fails
    with pytest.raises(
        AddresseeError, match=r"^pose.source: .*MediaPipe is not installed; run `make mediapipe`"
    ) as info:
        MediaPipePose()
    assert "\n" not in str(info.value)


# --- the pipeline with pose.source=mediapipe --------------------------------------------------------------------


@pytest.fixture(scope="module")
def raw_slot(tmp_path_factory):
    """A one-slot raw synthetic recording (video + OpenPose JSON + annotations)."""
    return write_raw_corpus(SyntheticConfig(seed=0, scale=0.05, n_slots=1), tmp_path_factory.mktemp("raw"), quiet=True)


class JsonEstimator:
    """A fake MediaPipePose that 'estimates' exactly the OpenPose JSON of the frame it is shown (frames are
    recognised by their pixels: a held frame has the JSON of the frame it repeats)."""

    def __init__(self, slot_dir):
        video = VideoReader(slot_dir / "naovideo.avi")
        self.poses = {}
        for k in range(video.frame_count):
            path = slot_dir / "openpose" / f"naovideo_{k:012d}_keypoints.json"
            self.poses[self.key(video.frame(k))] = read_openpose_json(path, video.width, video.height)
        video.close()
        self.frames, self.passes, self.seconds, self.closed = 0, 0, 0.0, False

    @staticmethod
    def key(image: np.ndarray) -> str:
        return hashlib.sha1(image.tobytes()).hexdigest()

    def __call__(self, image_bgr: np.ndarray, time_ms: float | None = None) -> list[np.ndarray]:
        assert time_ms is not None  # preprocessing gives every frame's time (the landmarker tracks by it)
        self.frames += 1
        self.passes += 2
        self.seconds += 0.01
        return [pose.copy() for pose in self.poses[self.key(image_bgr)]]

    def close(self) -> None:
        self.closed = True


@pytest.mark.slow
def test_mediapipe_source_gives_the_openpose_store_for_the_same_poses(raw_slot, tmp_path, monkeypatch, capsys):
    fake = JsonEstimator(raw_slot / "slot00")
    made = []
    monkeypatch.setattr(preprocess_slot, "MediaPipePose", lambda **settings: made.append(settings) or fake)
    root = tmp_path / "corpus"
    shutil.copytree(raw_slot / "slot00", root / "slot00", ignore=shutil.ignore_patterns("openpose"))  # no JSON
    args = ["annotations.format=csv"]
    openpose = compose([f"corpus.root={raw_slot}", f"output={tmp_path / 'op'}", *args], "preprocess")
    expected = pipeline.preprocess(openpose, quiet=True)
    overrides = [f"corpus.root={root}", f"output={tmp_path / 'mp'}", "pose.source=mediapipe", *args]
    summary = pipeline.preprocess(compose([*overrides, "pose.mediapipe.max_people=3"], "preprocess"), quiet=True)
    assert made == [{"max_people": 3, "model_complexity": 1, "min_detection_confidence": 0.5, "min_visibility": 0.5,
                     "mask_margin": 0.15, "face_rule": "eyes", "finder": "landmarker"}] and fake.closed  # fmt: skip
    a, b = SequenceStore(tmp_path / "op").slots[0], SequenceStore(tmp_path / "mp").slots[0]
    np.testing.assert_array_equal(a.faces, b.faces)
    np.testing.assert_array_equal(a.poses, b.poses)
    pd.testing.assert_frame_equal(a.frames, b.frames)
    total, reference = summary["total"], expected["total"]
    assert total["sequences"] == reference["sequences"] and total["dropped"] == reference["dropped"]
    assert reference["pose_frames"] == 0 and total["pose_frames"] == fake.frames == total["frames_read"] > 0
    assert total["frames_read"] >= reference["frames_read"]  # MediaPipe reads a frame before knowing who is in it
    assert total["pose_passes"] == 2 * fake.frames and total["pose_seconds"] == pytest.approx(0.01 * fake.frames)
    capsys.readouterr()
    pipeline.print_summary(summary, str(tmp_path / "mp"))
    assert f"MediaPipe poses: {fake.frames} frames, {2 * fake.frames} passes" in capsys.readouterr().out


def test_unknown_pose_source_is_one_line(raw_slot, tmp_path):
    cfg = compose([f"corpus.root={raw_slot}", f"output={tmp_path}", "pose.source=alphapose"], "preprocess")
    with pytest.raises(AddresseeError, match="pose.source: is 'alphapose'; expected openpose or mediapipe"):
        pipeline.preprocess(cfg, quiet=True)


# --- the real MediaPipe ---------------------------------------------------------------------------------------


def assert_contract(people: list[np.ndarray], width: int, height: int) -> None:
    for pose in people:
        assert pose.dtype == np.float32 and pose.shape == (18, 3)
        detected = pose[:, 2] > 0
        assert (pose[~detected] == 0).all() and (pose[:, 2] <= 1).all()
        assert (pose[detected, 0] < width).all() and (pose[detected, 1] < height).all() and (pose >= 0).all()


def test_real_mediapipe_finds_two_photographed_people_and_keeps_the_contract(raw_slot):
    """Two copies of a portrait photograph (matplotlib's sample image) side by side: two real people, found
    one per half, each with a nose (the face rule, on by default, keeps a face turned to the camera). The
    synthetic corpus's drawn people are checked for the contract only: MediaPipe finds nobody in most of
    its frames (README)."""
    import mediapipe  # noqa: F401  installed by `make test`: missing is a failure
    from matplotlib import cbook

    portrait = cv2.imread(str(cbook.get_sample_data("grace_hopper.jpg", asfileobj=False)))
    half = cv2.resize(portrait, (400, H))[:, : W // 2]
    estimator = MediaPipePose(max_people=3)
    try:
        people = estimator(np.concatenate([half, half], axis=1))
        assert_contract(people, W, H)
        assert len(people) == 2 and estimator.passes == 3
        noses = sorted(float(p[0, 0]) for p in people if p[0, 2] > 0)
        assert len(noses) == 2 and noses[0] < W / 2 < noses[1]
        assert estimator(np.full((H, W, 3), 128, dtype=np.uint8)) == []
        video = VideoReader(raw_slot / "slot00" / "naovideo.avi")
        for k in range(0, video.frame_count, video.frame_count // 5):
            assert_contract(estimator(video.frame(k)), video.width, video.height)
        video.close()
    finally:
        estimator.close()


def test_the_landmarker_finds_both_photographed_people_in_one_pass_and_keeps_time_order(tmp_path, monkeypatch):
    """The Tasks API's PoseLandmarker on the wheel's own networks (bundled into the cache on first use):
    two portraits in the lower corners of a wide frame, in one pass, each once, also when tracked; the
    same time again is the same answer, an earlier time starts anew."""
    from matplotlib import cbook

    monkeypatch.setenv("ADDRESSEE_CACHE", str(tmp_path / "cache"))
    portrait = cv2.imread(str(cbook.get_sample_data("grace_hopper.jpg", asfileobj=False)))
    small = cv2.resize(portrait, (170, 200))
    frame = np.full((480, 960, 3), 128, dtype=np.uint8)
    frame[280:, :170], frame[280:, -170:] = small, small
    estimator = MediaPipePose(max_people=4, finder="landmarker")
    try:
        bundles = list((tmp_path / "cache" / "mediapipe").glob("pose_landmarker_full-*.task"))
        assert len(bundles) == 1 and bundles[0].with_suffix(".sha256").is_file()
        ids = {}
        for time_ms in (0.0, 80.0, 160.0):  # found, then tracked: never a person twice, each keeps their id
            people = estimator(frame, time_ms)
            assert_contract(people, 960, 480)
            noses = sorted(float(p[0, 0]) for p in people if p[0, 2] > 0)
            assert len(people) == 2 and len(noses) == 2 and noses[0] < 170 < 790 < noses[1], (time_ms, noses)
            for pose, person in zip(people, estimator.ids, strict=True):
                assert ids.setdefault("left" if pose[0, 0] < 480 else "right", person) == person
        assert sorted(ids.values()) == [0, 1]
        assert estimator.passes == 3 + 1  # and one masked search, on the first frame (fewer than 4 found)
        again = estimator.landmarker.last
        estimator(frame, 160.0)
        assert estimator.landmarker.last is again  # the same time: the same answer, no new pass of the graph
        assert len(estimator(frame, 0.0)) == 2  # back in time: a fresh graph, both found again
        assert estimator(np.full((480, 960, 3), 128, dtype=np.uint8), 80.0) == []
    finally:
        estimator.close()


def test_the_landmarker_finds_the_second_of_two_portraits_side_by_side_by_a_masked_search(tmp_path, monkeypatch):
    """Two portraits side by side: the landmarker's detector keeps one of the two (their person boxes,
    extrapolated from a face, overlap). The masked search finds the other from the first frame and
    tracks them, on a thread of its own beside the landmarker; while it finds nobody it looks every
    SEARCH_EVERY frames only."""
    from matplotlib import cbook

    from addressee.perception.vision.mediapipe import SEARCH_EVERY

    monkeypatch.setenv("ADDRESSEE_CACHE", str(tmp_path / "cache"))
    portrait = cv2.imread(str(cbook.get_sample_data("grace_hopper.jpg", asfileobj=False)))
    small = cv2.resize(portrait, (400, 470))
    frame = np.full((480, 880, 3), 128, dtype=np.uint8)
    frame[10:, 20:420], frame[10:, 460:860] = small, small
    estimator = MediaPipePose(max_people=2, finder="landmarker")
    try:
        assert len(estimator.landmarker(cv2.cvtColor(frame, cv2.COLOR_BGR2RGB), 0.0)) == 1  # alone, it sees one
        estimator.landmarker.close()
        estimator.landmarker = type(estimator.landmarker)(tmp_path / "cache" / "mediapipe", 2)
        threads, search = [], estimator._masked_search  # where each search runs
        monkeypatch.setattr(
            estimator, "_masked_search", lambda *a: threads.append(threading.current_thread().name) or search(*a)
        )
        for k in range(3):
            people = estimator(frame, 80.0 * k)
            assert_contract(people, 880, 480)
            noses = sorted(float(p[0, 0]) for p in people if p[0, 2] > 0)
            assert len(noses) == 2 and noses[0] < 440 < noses[1], (k, noses)
        assert estimator.passes == 6  # the landmarker and the search on each frame: the search tracks someone
        # the first search waits for the landmarker's people; tracking, it runs beside the landmarker
        assert threads[0] == threading.main_thread().name and [t[:11] for t in threads[1:]] == ["pose-search"] * 2
        alone = frame.copy()
        alone[:, 440:] = 128  # one portrait left: the search finds nobody, then waits
        passes = estimator.passes
        for k in range(3, 3 + 2 * SEARCH_EVERY):
            assert len(estimator(alone, 80.0 * k)) == 1
        # the first frame: the landmarker, the search beside it and (the search lost her) the third look;
        # then the landmarker on each frame and, the search waiting, one search in SEARCH_EVERY frames
        assert estimator.passes - passes == 2 * SEARCH_EVERY + 3
    finally:
        estimator.close()


def test_an_unknown_finder_is_one_line():
    with pytest.raises(AddresseeError, match="pose.mediapipe.finder: is 'both'; expected passes or landmarker"):
        MediaPipePose(finder="both", detector=lambda image: None)
