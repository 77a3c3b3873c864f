"""The one per-frame step (`speaker_frame`): who is who, face crop, drop reason — for every caller."""

from __future__ import annotations

import cv2
import numpy as np

from addressee.data.synthetic.corpus import SyntheticConfig, _slot_setup
from addressee.data.synthetic.render import render_frame
from addressee.perception.vision.face import crop_face
from addressee.perception.vision.frame import MISSING_FACE, MISSING_POSE, speaker_frame
from addressee.perception.vision.keypoints import normalise_keypoints, order_people


def person(x: float, nose: bool = True) -> np.ndarray:
    pose = np.zeros((18, 3), np.float32)
    for index, (dx, dy) in {0: (0, 0), 1: (0, 60), 2: (-40, 64), 5: (40, 64), 16: (-20, -5), 17: (20, -5)}.items():
        pose[index] = (x + dx, 150 + dy, 0.8)
    if not nose:
        pose[0] = 0.0
    return pose


def image() -> np.ndarray:
    rng = np.random.default_rng(0)
    return rng.integers(0, 256, (480, 640, 3), dtype=np.uint8)


def test_speaker_frame_crops_the_speaker_by_side():
    frame = image()
    left, right = person(180), person(460)
    for side, pose in ((0, left), (1, right)):
        got = speaker_frame(frame, [right, left], side)  # detection order does not matter: who is who
        assert got.reason is None and got.face.shape == (50, 50, 3) and got.face.dtype == np.uint8
        # crop, then BGR → RGB: the very pixels of converting the whole frame first
        np.testing.assert_array_equal(got.face, crop_face(cv2.cvtColor(frame, cv2.COLOR_BGR2RGB), pose))
        np.testing.assert_array_equal(got.pose, normalise_keypoints(pose, 640, 480))


def test_speaker_frame_reasons_and_lazy_image():
    reads = []

    def read():
        reads.append(1)
        return image()

    assert speaker_frame(read, [person(300)], 0).reason == MISSING_POSE  # who is who needs both people
    assert not reads  # a frame without both people is never decoded
    got = speaker_frame(read, [person(180, nose=False), person(460)], 0)
    assert got.reason == MISSING_FACE and got.face is None and got.pose is None and len(reads) == 1


def test_synthetic_frames_go_through_the_same_step():
    """A rendered synthetic frame cut by `speaker_frame` equals the spec's steps done by hand."""
    rng, scene, _ = _slot_setup(SyntheticConfig(scale=0.05, n_slots=1), 0)
    still = {"yaw": 0.0, "pitch": 0.0, "body": 0.0, "eyes": np.zeros(2), "arm": 0.0, "arm_dir": 0.0}
    frame, people = render_frame(scene, [still, still], np.zeros(2), 0, 1.0, rng, [0.5, 0.0])
    got = speaker_frame(frame, people, 1)
    ordered = order_people(people)
    assert got.reason is None
    np.testing.assert_array_equal(got.face, cv2.cvtColor(crop_face(frame, ordered[1]), cv2.COLOR_BGR2RGB))
