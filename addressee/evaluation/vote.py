"""The utterance vote of method §8, as a NumPy core: every sequence votes for its arg-max class with
weight exp(its max log-probability) (its softmax confidence); the class with the largest total wins.

The offline scoring (`metrics.vote`, over a predictions table) and a streaming estimator (one
`RunningVote` per utterance, updated window by window) both call `ballots` and `winner`."""

from __future__ import annotations

import numpy as np


def ballots(probs: np.ndarray) -> np.ndarray:
    """Class probabilities [N, C] → ballots [N, C]: each row's confidence at its arg-max class, 0 elsewhere."""
    probs = np.asarray(probs)
    out = np.zeros_like(probs)
    rows = np.arange(len(probs))
    out[rows, probs.argmax(axis=1)] = probs.max(axis=1)
    return out


def winner(totals: np.ndarray) -> np.ndarray:
    """Summed ballots [..., C] → the winning class index [...] (ties go to the lower index)."""
    return np.asarray(totals).argmax(axis=-1)


class RunningVote:
    """The vote over an utterance's sequences so far: `add` one sequence's probabilities [C] (or several,
    [n, C]), read `prediction` (class index) after each — the answer after 0.8, 1.6, 2.4 s …"""

    def __init__(self, n_classes: int):
        self.totals = np.zeros(n_classes, dtype=np.float64)
        self.count = 0

    def add(self, probs: np.ndarray) -> int:
        probs = np.atleast_2d(np.asarray(probs, dtype=np.float64))
        self.totals += ballots(probs).sum(axis=0)
        self.count += len(probs)
        return self.prediction

    @property
    def prediction(self) -> int:
        if self.count == 0:
            raise ValueError("no sequence has voted yet")
        return int(winner(self.totals))
