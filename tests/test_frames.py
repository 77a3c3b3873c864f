from __future__ import annotations

import numpy as np
import pytest

from addressee.data.sequences import sequence_frames
from addressee.perception.vision.face import crop_face, face_box
from addressee.perception.vision.keypoints import normalise_keypoints, order_people, pixel_keypoints


def pose_with(points: dict[int, tuple[float, float]]) -> np.ndarray:
    pose = np.zeros((18, 3), np.float32)
    for index, (x, y) in points.items():
        pose[index] = (x, y, 0.9)
    return pose


def test_face_box_radius_rules():
    # 0.6 × |nose − neck| = 60 beats the ears (40) and the 30 px floor
    assert face_box(pose_with({0: (300, 200), 1: (300, 300), 16: (260, 200)}), 640, 480) == (240, 140, 120)
    # nothing but the nose: the 30 px floor
    assert face_box(pose_with({0: (300, 200)}), 640, 480) == (270, 170, 60)
    # an ear counts only when detected: a zeroed ear at (0, 0) must not blow the box up
    pose = pose_with({0: (300, 200), 17: (600, 200)})
    pose[17, 2] = 0.0
    assert face_box(pose, 640, 480)[2] == 60


def test_face_box_shifted_not_shrunk_and_no_nose():
    assert face_box(pose_with({0: (5, 470)}), 640, 480) == (0, 420, 60)
    assert face_box(pose_with({1: (300, 300)}), 640, 480) is None
    image = np.zeros((480, 640, 3), np.uint8)
    assert crop_face(image, pose_with({1: (300, 300)})) is None
    assert crop_face(image, pose_with({0: (5, 470)})).shape == (50, 50, 3)


def test_keypoint_scaling_round_trip():
    pose = pose_with({0: (0, 0), 1: (639, 479), 2: (320, 240)})
    normalised = normalise_keypoints(pose, 640, 480)
    assert normalised[0, :2].tolist() == [-1, -1] and normalised[1, :2].tolist() == [1, 1]
    assert (normalised[3] == 0).all()  # undetected stays (0, 0, 0)
    np.testing.assert_allclose(pixel_keypoints(normalised, 640, 480)[:3], pose[:3], atol=1e-4)


def test_order_people_keeps_two_most_confident_left_to_right():
    right = pose_with({0: (500, 100), 1: (500, 150)})
    left = pose_with({0: (100, 100), 1: (100, 150)})
    ghost = pose_with({0: (300, 100)})
    ghost[0, 2] = 0.1
    ordered = order_people([right, ghost, left])
    assert len(ordered) == 2
    assert ordered[0] is left and ordered[1] is right


@pytest.mark.parametrize(
    ("n", "expected"),
    [
        (4, []),
        (5, [[0, 1, 2, 3, 4, 3, 2, 1, 0, 1]]),
        (9, [[0, 1, 2, 3, 4, 5, 6, 7, 8, 7]]),
        (10, [list(range(10))]),
        (13, [list(range(10))]),
        (25, [list(range(10)), list(range(10, 20)), list(range(15, 25))]),
    ],
)
def test_sequence_frames(n, expected):
    assert [c.tolist() for c in sequence_frames(n)] == expected
