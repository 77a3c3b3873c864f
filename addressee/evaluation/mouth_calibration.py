"""Fitting the mouth cue's threshold on real recordings (docs/speakers.md#the-mouth-cue-on-real-faces).

A label that is not the cue itself: in a clip where one visible person speaks, the voice detector's
stretches of the clip's own sound say when that person speaks. Each frame ends a window (800 ms, the
mouth cue's own); the window is *speaking* when voice covers at least `SPEAKING_SHARE` of it and *silent*
when it covers at most `SILENT_SHARE`; windows in between (speech starting or ending inside) are left
out, and counted. The mouth's speaking score over the same window (`mouth_motion.speaking_score`) is the
cue. ROC AUC says how well the score separates the two; the operating point is the threshold with the
largest Youden J (true-positive rate − false-positive rate).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.stats import rankdata

from addressee.perception.vision.mouth_motion import speaking_score

SPEAKING_SHARE, SILENT_SHARE = 0.75, 0.25


def window_scores(times_ms: np.ndarray, openings: np.ndarray, window_ms: float = 800.0) -> np.ndarray:
    """The speaking score over [t − window_ms, t] for each frame time t (NaN where too few mouths)."""
    times, values = np.asarray(times_ms, dtype=np.float64), np.asarray(openings, dtype=np.float64)
    if times.shape != values.shape:
        raise ValueError(f"times {times.shape} and openings {values.shape} differ in shape")
    return np.array([speaking_score(values[(times >= t - window_ms) & (times <= t)]) for t in times])


def speech_share(times_ms: np.ndarray, segments: Sequence[tuple[float, float]], window_ms: float = 800.0) -> np.ndarray:
    """The share of [t − window_ms, t] that `segments` (start_ms, end_ms) cover, for each time t."""
    shares = []
    for t in np.asarray(times_ms, dtype=np.float64):
        start = t - window_ms
        covered = sum(max(0.0, min(t, b) - max(start, a)) for a, b in segments)
        shares.append(min(1.0, covered / window_ms))
    return np.array(shares)


def labels_of(shares: np.ndarray) -> np.ndarray:
    """1 speaking, 0 silent, -1 left out (speech starting or ending inside the window)."""
    shares = np.asarray(shares, dtype=np.float64)
    return np.where(shares >= SPEAKING_SHARE, 1, np.where(shares <= SILENT_SHARE, 0, -1))


def roc_auc(scores: np.ndarray, labels: np.ndarray) -> float:
    """The probability that a speaking window scores above a silent one (ties count half): the ROC AUC,
    by the Mann–Whitney U statistic. NaN without both classes."""
    scores, labels = np.asarray(scores, dtype=np.float64), np.asarray(labels)
    positive, negative = scores[labels == 1], scores[labels == 0]
    if not len(positive) or not len(negative):
        return float("nan")
    ranks = rankdata(np.concatenate([positive, negative]))  # ranks from 1, ties sharing their mean
    u = ranks[: len(positive)].sum() - len(positive) * (len(positive) + 1) / 2
    return float(u / (len(positive) * len(negative)))


@dataclass(frozen=True)
class Rates:
    threshold: float
    true_positive: float  # the share of speaking windows at or above the threshold
    false_positive: float  # the share of silent windows at or above it

    @property
    def youden(self) -> float:
        return self.true_positive - self.false_positive


def rates_at(scores: np.ndarray, labels: np.ndarray, threshold: float) -> Rates:
    scores, labels = np.asarray(scores, dtype=np.float64), np.asarray(labels)
    positive, negative = scores[labels == 1], scores[labels == 0]
    tpr = float((positive >= threshold).mean()) if len(positive) else float("nan")
    fpr = float((negative >= threshold).mean()) if len(negative) else float("nan")
    return Rates(float(threshold), tpr, fpr)


def operating_point(scores: np.ndarray, labels: np.ndarray) -> Rates:
    """The threshold with the largest Youden J over every score seen (the smallest such threshold on a tie)."""
    scores, labels = np.asarray(scores, dtype=np.float64), np.asarray(labels)
    candidates = np.unique(scores[labels >= 0])
    if not len(candidates):
        raise ValueError("no labelled window to fit a threshold on")
    return max((rates_at(scores, labels, t) for t in candidates), key=lambda r: (r.youden, -r.threshold))
