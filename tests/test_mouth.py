"""The mouth's opening and motion (addressee/perception/vision/mouth_opening.py and mouth_motion.py), on
rendered synthetic frames whose mouths open by a known amount (`talk`), and on made-up opening series for
the scores and the streaming state."""

from __future__ import annotations

import numpy as np
import pytest

from addressee.data.synthetic.gaze import FaceState, listener_frame, script_utterance
from addressee.data.synthetic.render import render_frame
from addressee.data.synthetic.scene import make_scene
from addressee.errors import AddresseeError
from addressee.perception.vision.keypoints import order_people
from addressee.perception.vision.mouth_motion import SPEAKING_THRESHOLD, MouthMotion, segments, speaking_score
from addressee.perception.vision.mouth_opening import MouthOpening, face_height

LEVELS = np.tile([0.0, 0.25, 0.5, 0.75, 1.0], 4)  # the talker's mouth opening, frame by frame


def render(seed: int, talks: np.ndarray) -> list[tuple[np.ndarray, list[np.ndarray]]]:
    """Frames of a synthetic scene in which the left person talks by `talks` (0..1) and the right one is
    silent, each with both people's poses ordered left to right."""
    rng = np.random.default_rng(seed)
    scene = make_scene(rng, "test")
    states = [FaceState(), FaceState()]
    script = script_utterance(rng, scene, scene.speakers[0], "ROBOT", len(talks), states[0])
    out = []
    for i, talk in enumerate(talks):
        per_person = [script[i], listener_frame(rng, scene.speakers[1], states[1])]
        image, detections = render_frame(scene, per_person, np.zeros(2), 0, scene.light, rng, [float(talk), 0.0])
        people = order_people(detections)
        assert len(people) == 2
        out.append((image, people))
    return out


def openings(mouth: MouthOpening, frames, person: int) -> np.ndarray:
    side = ("left", "right")[person]
    values = [mouth(image, people[person], side) for image, people in frames]
    return np.array([np.nan if v is None else v for v in values], dtype=np.float64)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_pixels_opening_grows_with_talk(seed):
    mouth = MouthOpening(backend="pixels")
    values = openings(mouth, render(seed, LEVELS), 0)
    assert mouth.found == len(LEVELS) and mouth.missed == mouth.no_face_keypoints == 0
    assert np.corrcoef(LEVELS, values)[0, 1] > 0.85
    means = [values[LEVELS == level].mean() for level in np.unique(LEVELS)]
    assert np.all(np.diff(means) > 0), means
    assert 0.01 < means[0] < 0.06 and 0.1 < means[-1] < 0.2  # a shut cartoon mouth is a 3 px line


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_speaking_score_separates_talker_from_silent(seed):
    frames = render(seed, LEVELS)
    mouth = MouthOpening(backend="pixels")
    talker, silent = speaking_score(openings(mouth, frames, 0)), speaking_score(openings(mouth, frames, 1))
    assert talker > 2 * SPEAKING_THRESHOLD["pixels"] and silent < 0.6 * SPEAKING_THRESHOLD["pixels"], (talker, silent)


def test_facemesh_finds_faces_in_face_regions():
    """Face Mesh on the whole 640×480 frame finds no cartoon face; on the pose's face regions it finds most
    closed-mouth faces, and on a region moved off the face (the pose's face keypoints shifted above it,
    the neck dropped so the face's height comes from the eyes and ears) almost none: the region follows
    the pose."""
    frames = render(1, np.zeros(10))
    mouth = MouthOpening()
    values = np.concatenate([openings(mouth, frames, 0), openings(mouth, frames, 1)])
    assert mouth.found >= 14 and mouth.found + mouth.missed == 20
    found = values[np.isfinite(values)]
    assert np.all((found >= 0) & (found < 0.15))  # a shut mouth: the lip gap a small part of the face's height
    mouth.close()
    off_face = MouthOpening()
    for image, people in frames:
        for side, pose in zip(("left", "right"), people, strict=True):
            moved = pose.copy()
            moved[[0, 14, 15, 16, 17], 1] -= 120  # nose, eyes, ears: above the face
            moved[1] = 0.0
            off_face(image, moved, side)
    assert off_face.found <= 4
    off_face.close()


@pytest.mark.parametrize("backend", ["facemesh", "pixels"])
def test_no_face_keypoints_give_none(backend):
    image, people = render(0, np.zeros(1))[0]
    pose = people[0].copy()
    pose[[0, 14, 15, 16, 17]] = 0.0  # a person seen from behind: no face keypoints
    mouth = MouthOpening(backend=backend)
    assert mouth(image, pose, "left") is None
    assert mouth.no_face_keypoints == 1 and mouth.found == mouth.missed == 0
    assert mouth(image, people[0], "left") is not None or backend == "facemesh"


def test_face_height_from_the_pose():
    pose = np.zeros((18, 3), np.float32)
    assert face_height(pose) is None
    pose[[2, 5]] = [[100, 200, 1], [180, 200, 1]]  # shoulders 80 px apart: the fallback
    assert face_height(pose) == pytest.approx(40.0)
    pose[[14, 15]] = [[130, 100, 1], [150, 100, 1]]  # eyes 20 px apart: 60 px, the shoulders unused
    assert face_height(pose) == pytest.approx(60.0)
    pose[[16, 17]] = [[110, 105, 1], [170, 105, 1]]  # ears 60 px apart: 78 px, the largest
    assert face_height(pose) == pytest.approx(78.0)


def test_bad_settings_refused():
    with pytest.raises(AddresseeError, match="speech.mouth.backend"):
        MouthOpening(backend="lips")
    with pytest.raises(AddresseeError, match="speech.mouth.backend"):
        MouthMotion(backend="lips")
    with pytest.raises(AddresseeError, match=r"\[18, 3\]"):
        MouthOpening(backend="pixels")(np.zeros((48, 64, 3), np.uint8), np.zeros((17, 3)))


def test_speaking_score_needs_three_openings():
    assert np.isnan(speaking_score(np.array([0.1, np.nan, 0.2, np.nan])))
    assert speaking_score(np.array([0.1, np.nan, 0.2, 0.3])) == pytest.approx(np.std([0.1, 0.2, 0.3]))
    assert speaking_score(np.full(10, 0.08)) == pytest.approx(0.0, abs=1e-12)  # a mouth held open does not move


def test_streaming_score_equals_offline():
    rng = np.random.default_rng(3)
    times = 80.0 * np.arange(60)
    values = {side: rng.uniform(0.0, 0.15, 60) for side in ("left", "right")}
    values["left"][rng.random(60) < 0.2] = np.nan
    motion = MouthMotion()
    for k, t in enumerate(times):
        for side in values:
            opening = values[side][k]
            motion.push(side, t, None if np.isnan(opening) else opening)
    for start, end in ((0.0, 800.0), (400.0, 2000.0), (1000.0, 4720.0), (4000.0, 4100.0)):
        for side in values:
            inside = (times >= start) & (times <= end)
            score, used = motion.score(side, start, end)
            expected = speaking_score(values[side][inside])
            assert used == int(np.isfinite(values[side][inside]).sum())
            assert score == pytest.approx(expected, nan_ok=True)
    motion.forget(2000.0)
    assert motion.score("left", 0.0, 1999.0) == (pytest.approx(np.nan, nan_ok=True), 0)
    assert motion.score("nobody", 0.0, 5000.0)[1] == 0


def _talk_series() -> tuple[np.ndarray, np.ndarray]:
    """Openings every 80 ms: silent 0–2 s, talking 2–5 s with a half-second pause in which the mouth moves
    a little (between the off and on thresholds), silent 5–8 s."""
    rng = np.random.default_rng(5)
    times = 80.0 * np.arange(100)
    values = 0.03 + rng.normal(0.0, 0.002, 100)
    talking = (times >= 2000) & (times < 5000)
    pause = (times >= 3200) & (times < 3700)
    values[talking] += 0.06 * rng.random(talking.sum())  # std ≈ 0.017
    values[pause] = 0.05 + 0.02 * rng.random(pause.sum())  # std ≈ 0.006: under the on, over the off threshold
    return times, values


def test_mouth_only_speaking_with_hysteresis():
    times, values = _talk_series()
    motion = MouthMotion(window_ms=800.0, threshold=0.010, off_ratio=0.5)
    states = []
    for t, v in zip(times, values, strict=True):
        motion.push("left", t, v)
        states.append(motion.speaking("left", t))
    states = np.array(states)
    assert not states[times < 2000].any()
    assert states[(times >= 2400) & (times < 5000)].all()  # on within half a window, kept through the pause
    assert not states[times >= 5800].any()
    # without hysteresis (off at the on threshold) the pause breaks the turn
    strict = MouthMotion(window_ms=800.0, threshold=0.010, off_ratio=1.0)
    strict_states = []
    for t, v in zip(times, values, strict=True):
        strict.push("left", t, v)
        strict_states.append(strict.speaking("left", t))
    assert not np.array(strict_states)[(times >= 3600) & (times < 4000)].all()


def test_segments_offline():
    times, values = _talk_series()
    found = segments(times, values, window_ms=800.0, threshold=0.010, off_ratio=0.5)
    assert len(found) == 1
    start, end = found[0]
    # the standard deviation rises with the first talking frames and, with hysteresis, falls once the
    # window is nearly all silence: within half a window before the start and after the end
    assert 1600 <= start <= 2100 and 4900 <= end <= 5400 + 80
    assert segments(times, np.full(100, np.nan)) == []
    with pytest.raises(AddresseeError, match="times"):
        segments(times, values[:-1])
