"""Leave-one-interaction-out folds and the validation draw (method §7)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from addressee.errors import AddresseeError


@dataclass(frozen=True)
class FoldSplit:
    """Row indices into a store's `sequences` table."""

    fold: int
    train: np.ndarray
    val: np.ndarray
    test: np.ndarray


def split_fold(
    sequences: pd.DataFrame, labels: np.ndarray, fold: int, val_per_class: int, seed: int, where: str = "store"
) -> FoldSplit:
    """Fold k tests on slot k; `val_per_class` sequences of each class, drawn (seeded) from the other
    slots, validate; the rest train. `sequences` and `labels` are the task's rows (GROUP already gone
    for 3-class); `labels` are their class indices.
    """
    slots = sequences["slot"].to_numpy()
    n_slots = int(sequences["slot"].max()) + 1
    if not 0 <= fold < n_slots:
        raise AddresseeError(
            where, f"fold {fold} does not exist: the store has {n_slots} slots (folds 0–{n_slots - 1})"
        )
    test = np.flatnonzero(slots == fold)
    if len(test) == 0:
        raise AddresseeError(where, f"slot {fold} has no sequences for this task, so fold {fold} has no test set")
    if val_per_class < 0:
        raise AddresseeError("data.val_per_class", f"must be 0 or more sequences per class, not {val_per_class}")
    pool = np.flatnonzero(slots != fold)
    if len(pool) == 0:
        raise AddresseeError(
            where, f"has {n_slots} slot(s) and fold {fold} holds out slot {fold}, so no slot is left to train on"
        )
    rng = np.random.default_rng(seed)
    drawn: list[np.ndarray] = []
    for c in np.unique(labels):
        members = pool[labels[pool] == c]
        if len(members) < val_per_class + 1:
            raise AddresseeError(
                where,
                f"fold {fold}: class {c} has {len(members)} training sequences, too few to draw {val_per_class} "
                "for validation and still train on it (lower data.val_per_class or use a larger corpus)",
            )
        drawn.append(rng.choice(members, size=val_per_class, replace=False))
    val = np.sort(np.concatenate(drawn)) if drawn else np.array([], dtype=np.int64)
    train = np.setdiff1d(pool, val)
    split = FoldSplit(fold, train, val, test)
    check_no_leak(sequences, split)
    return split


def check_no_leak(sequences: pd.DataFrame, split: FoldSplit) -> None:
    """Guard: no sequence of the held-out slot (or its flipped copies) in training or validation, and no
    sequence in two sets. Raises — a leak is a bug, and a silent one would inflate every score."""
    slots = sequences["slot"].to_numpy()
    for name, rows in (("training", split.train), ("validation", split.val)):
        if (slots[rows] == split.fold).any():
            raise RuntimeError(f"fold {split.fold}: a sequence of the held-out slot reached the {name} set")
    if np.intersect1d(split.train, split.val).size or np.intersect1d(split.val, split.test).size:
        raise RuntimeError(f"fold {split.fold}: a sequence is in two of training / validation / test")
    held_out_speakers = set(sequences["speaker"].to_numpy()[split.test])
    seen = set(sequences["speaker"].to_numpy()[np.concatenate([split.train, split.val])])
    if held_out_speakers & seen:
        raise RuntimeError(f"fold {split.fold}: speaker(s) {sorted(held_out_speakers & seen)} are in training and test")
