from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from addressee.data.folds import FoldSplit, check_no_leak, split_fold
from addressee.data.store import SequenceStore
from addressee.errors import AddresseeError
from addressee.labels import encode


@pytest.fixture(scope="module")
def task(tiny_store):
    seq = SequenceStore(tiny_store).sequences
    labels, kept = encode(seq["addressee"].to_numpy(), "three_class")
    return seq[kept].reset_index(drop=True), labels


def test_no_fold_leaks(task):
    seq, labels = task
    for fold in range(3):
        split = split_fold(seq, labels, fold, val_per_class=3, seed=0)
        slots = seq["slot"].to_numpy()
        assert (slots[split.test] == fold).all() and len(split.test) == (slots == fold).sum()
        assert not (slots[np.concatenate([split.train, split.val])] == fold).any()
        assert np.bincount(labels[split.val]).tolist() == [3, 3, 3]
        everything = np.concatenate([split.train, split.val, split.test])
        assert sorted(everything.tolist()) == list(range(len(seq)))  # nothing lost, nothing twice


def test_validation_draw_is_seeded(task):
    seq, labels = task
    a, b = (split_fold(seq, labels, 1, 3, seed=7).val for _ in range(2))
    assert np.array_equal(a, b)
    assert not np.array_equal(a, split_fold(seq, labels, 1, 3, seed=8).val)


def test_guard_catches_a_leak(task):
    seq, labels = task
    split = split_fold(seq, labels, 0, 3, seed=0)
    leaky = FoldSplit(0, np.append(split.train, split.test[0]), split.val, split.test)
    with pytest.raises(RuntimeError, match="held-out slot"):
        check_no_leak(seq, leaky)


def test_too_few_for_validation(task):
    seq, labels = task
    with pytest.raises(AddresseeError, match="too few to draw 500"):
        split_fold(seq, labels, 0, 500, seed=0)
    with pytest.raises(AddresseeError, match="fold 7 does not exist"):
        split_fold(seq, labels, 7, 3, seed=0)


def test_binary_keeps_group():
    seq = pd.Series(["ROBOT", "GROUP", "LEFT", "RIGHT"])
    three, kept3 = encode(seq.to_numpy(), "three_class")
    two, kept2 = encode(seq.to_numpy(), "binary")
    assert three.tolist() == [0, 1, 2] and kept3.tolist() == [True, False, True, True]
    assert two.tolist() == [0, 0, 1, 1] and kept2.all()
