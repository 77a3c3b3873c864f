"""The one place that knows label names and index orders (method §1)."""

from __future__ import annotations

from typing import Literal

import numpy as np

Labeling = Literal["three_class", "binary"]

#: Addressee names as stored in a sequence store. GROUP = the robot and the other person.
ADDRESSEES: tuple[str, ...] = ("ROBOT", "LEFT", "RIGHT", "GROUP")
#: method §1 index orders.
CLASSES: dict[str, tuple[str, ...]] = {
    "three_class": ("ROBOT", "LEFT", "RIGHT"),
    "binary": ("ADDRESSED", "NOT_ADDRESSED"),
}
#: How each stored addressee maps onto each labeling; missing = not part of that task.
_TO_CLASS: dict[str, dict[str, str]] = {
    "three_class": {"ROBOT": "ROBOT", "LEFT": "LEFT", "RIGHT": "RIGHT"},  # GROUP is binary-only
    "binary": {"ROBOT": "ADDRESSED", "GROUP": "ADDRESSED", "LEFT": "NOT_ADDRESSED", "RIGHT": "NOT_ADDRESSED"},
}
#: What a horizontal mirror does to an addressee (method §5).
MIRRORED: dict[str, str] = {"LEFT": "RIGHT", "RIGHT": "LEFT", "ROBOT": "ROBOT", "GROUP": "GROUP"}
#: Names the reference implementation uses (its CSVs, Vernissage annotations).
REFERENCE_NAMES: dict[str, str] = {"NAO": "ROBOT", "PLEFT": "LEFT", "PRIGHT": "RIGHT", "GROUP": "GROUP"}
#: The reference's class indices (its label files' LABEL column); its 3-class training uses the first three.
REFERENCE_LABELS: dict[str, int] = {"NAO": 0, "PLEFT": 1, "PRIGHT": 2, "GROUP": 3}


def class_names(labeling: Labeling) -> tuple[str, ...]:
    if labeling not in CLASSES:
        raise ValueError(f"unknown labeling {labeling!r}; expected one of {sorted(CLASSES)}")
    return CLASSES[labeling]


def encode(addressees: np.ndarray, labeling: Labeling) -> tuple[np.ndarray, np.ndarray]:
    """Map stored addressee names to class indices.

    Returns `(labels, kept)`: int64 class indices for the kept entries and the boolean mask of entries
    that belong to the task (3-class drops GROUP).
    """
    names = class_names(labeling)
    mapping = _TO_CLASS[labeling]
    index = {name: i for i, name in enumerate(names)}
    addressees = np.asarray(addressees).astype(str)
    kept = np.isin(addressees, list(mapping))
    labels = np.array([index[mapping[a]] for a in addressees[kept]], dtype=np.int64)
    return labels, kept
