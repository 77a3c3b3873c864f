"""Stable ids for the people of consecutive frames (addressee/perception/vision/person_ids.py)."""

from __future__ import annotations

import numpy as np

from addressee.perception.vision.person_ids import PersonIds


def person(x: float, y: float = 200.0, size: float = 100.0) -> np.ndarray:
    """A COCO-18 pose: keypoints spread over a box of `size` around (x, y), all detected."""
    rng = np.random.default_rng(int(x))
    pose = np.ones((18, 3), dtype=np.float32)
    pose[:, 0] = x + rng.uniform(-size / 2, size / 2, 18)
    pose[:, 1] = y + rng.uniform(-size / 2, size / 2, 18)
    return pose


def test_ids_follow_people_who_move_whatever_order_they_come_in():
    ids = PersonIds()
    first = ids.assign([person(100), person(400)])
    assert first == [0, 1]
    assert ids.assign([person(420), person(110)]) == [1, 0]  # reported the other way round, moved a little
    assert ids.assign([person(130), person(440), person(700)]) == [0, 1, 2]  # someone new: a new id


def test_a_person_out_of_view_keeps_their_id_for_a_while_then_it_is_gone():
    ids = PersonIds(keep_frames=2)
    assert ids.assign([person(100), person(400)]) == [0, 1]
    assert ids.assign([person(100)]) == [0]
    assert ids.assign([person(100), person(400)]) == [0, 1]  # back within keep_frames: the same id
    ids.assign([person(100)])
    ids.assign([person(100)])
    assert ids.assign([person(100), person(400)]) == [0, 2]  # gone longer: a new id


def test_two_people_never_share_an_id_and_a_jump_is_a_new_person():
    ids = PersonIds()
    assert ids.assign([person(100)]) == [0]
    assert ids.assign([person(105), person(110)]) in ([0, 1], [1, 0])
    assert ids.assign([person(900)]) == [2]  # far beyond half the person's size: someone else
    empty = np.zeros((18, 3), dtype=np.float32)
    assert len(set(ids.assign([empty, person(900)]))) == 2
