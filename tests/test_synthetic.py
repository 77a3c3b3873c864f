from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd

from addressee.data.store import SequenceStore
from addressee.data.synthetic import SyntheticConfig, synthetic_store
from tests.conftest import TINY


def test_same_seed_same_arrays(tiny_store, tmp_path):
    again = SequenceStore(synthetic_store(TINY, cache=tmp_path, quiet=True))
    first = SequenceStore(tiny_store)
    for a, b in zip(first.slots, again.slots, strict=True):
        np.testing.assert_array_equal(a.faces, b.faces)
        np.testing.assert_array_equal(a.poses, b.poses)
        pd.testing.assert_frame_equal(a.frames, b.frames)


def test_other_seed_other_corpus(tiny_store, tmp_path):
    other = SequenceStore(synthetic_store(dataclasses.replace(TINY, seed=1, n_slots=1), cache=tmp_path, quiet=True))
    assert not np.array_equal(other.slots[0].poses[:10], SequenceStore(tiny_store).slots[0].poses[:10])


def test_cached_until_parameters_change(tiny_store):
    stamp = (tiny_store / "store.json").stat().st_mtime_ns
    assert synthetic_store(TINY, cache=tiny_store.parent, quiet=True) == tiny_store
    assert (tiny_store / "store.json").stat().st_mtime_ns == stamp
    assert SyntheticConfig(scale=0.15, n_slots=3, swap_keypoints=False).key() != TINY.key()


def test_structure_like_vernissage(tiny_store):
    store = SequenceStore(tiny_store)
    seq = store.sequences
    assert set(seq["addressee"]) == {"ROBOT", "LEFT", "RIGHT", "GROUP"}
    assert seq.groupby("slot")["speaker"].nunique().eq(2).all()
    original = seq[~seq["flipped"]]
    counts = original["addressee"].value_counts()
    assert counts["ROBOT"] > max(counts["LEFT"], counts["RIGHT"], counts["GROUP"])  # ROBOT-dominant before flipping
    per_utterance = original.groupby(["slot", "utterance"]).size()
    assert per_utterance.min() == 1 and per_utterance.max() >= 3  # utterances span 1 to many sequences
    # the left person never addresses LEFT (before flipping): position in the image matters
    first = store.slots[0]
    poses = np.asarray(first.poses).reshape(-1, 10, 18, 3)
    rows = first.frames.iloc[::10]
    neck_x = poses[:, 0, 1, 0]
    left_speaker = rows["speaker"].str.endswith("person1").to_numpy() & ~rows["flipped"].to_numpy()
    assert (neck_x[left_speaker] < 0).all() and (neck_x[~left_speaker & ~rows["flipped"].to_numpy()] > 0).all()
    assert set(rows["addressee"][left_speaker]) <= {"ROBOT", "RIGHT", "GROUP"}
    missing = float((np.asarray(first.poses)[..., 2] == 0).mean())
    assert 0.0 < missing < 0.5
