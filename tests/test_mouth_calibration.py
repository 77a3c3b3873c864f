"""The mouth cue's calibration maths (addressee/evaluation/mouth_calibration.py): windows, labels, ROC AUC
and the operating point, against scikit-learn's and hand-worked values."""

from __future__ import annotations

import numpy as np
import pytest

from addressee.evaluation.mouth_calibration import (
    labels_of,
    operating_point,
    rates_at,
    roc_auc,
    speech_share,
    window_scores,
)
from addressee.perception.vision.mouth_motion import speaking_score


def test_window_scores_are_the_speaking_score_of_the_window_ending_at_each_frame():
    rng = np.random.default_rng(0)
    times = np.arange(0.0, 4000.0, 80.0)
    openings = rng.random(times.size)
    openings[[3, 17, 18]] = np.nan  # no mouth found there
    scores = window_scores(times, openings, 800.0)
    for k in (0, 2, 10, 20, 49):
        inside = (times >= times[k] - 800.0) & (times <= times[k])
        expected = speaking_score(openings[inside])
        assert scores[k] == pytest.approx(expected, nan_ok=True)
    assert np.isnan(scores[1])  # two openings: too few to score
    with pytest.raises(ValueError, match="differ in shape"):
        window_scores(times, openings[:-1])


def test_speech_share_and_labels():
    times = np.array([800.0, 1000.0, 1600.0, 2400.0, 3000.0])
    shares = speech_share(times, [(0.0, 900.0), (1500.0, 1700.0)], 800.0)
    # [0, 800] all voice; [200, 1000] 700 of 800; [800, 1600] 100 + 100; [1600, 2400] 100; [2200, 3000] none
    assert shares == pytest.approx([1.0, 0.875, 0.25, 0.125, 0.0])
    assert labels_of(shares).tolist() == [1, 1, 0, 0, 0]
    assert labels_of(np.array([0.5, 0.74, 0.26])).tolist() == [-1, -1, -1]  # speech starting or ending inside


def test_roc_auc_matches_scikit_learn_ties_included():
    from sklearn.metrics import roc_auc_score  # here: every worker collects every file, and this import takes ~1 s

    rng = np.random.default_rng(1)
    labels = rng.integers(0, 2, 300)
    scores = np.round(rng.normal(labels * 0.7, 1.0), 1)  # rounded: many ties
    assert roc_auc(scores, labels) == pytest.approx(roc_auc_score(labels, scores))
    with_left_out = np.concatenate([labels, [-1, -1]])
    assert roc_auc(np.concatenate([scores, [9.0, -9.0]]), with_left_out) == pytest.approx(roc_auc_score(labels, scores))
    assert np.isnan(roc_auc(np.array([1.0, 2.0]), np.array([1, 1])))  # one class only


def test_the_operating_point_has_the_largest_youden_j():
    from sklearn.metrics import roc_curve  # here: every worker collects every file, and this import takes ~1 s

    rng = np.random.default_rng(2)
    labels = rng.integers(0, 2, 400)
    scores = rng.normal(labels * 1.2, 1.0)
    point = operating_point(scores, labels)
    fpr, tpr, _ = roc_curve(labels, scores)
    assert point.youden == pytest.approx((tpr - fpr).max())
    assert rates_at(scores, labels, point.threshold) == point
    separable = operating_point(np.array([0.1, 0.2, 0.5, 0.9]), np.array([0, 0, 1, 1]))
    assert (separable.threshold, separable.true_positive, separable.false_positive) == (0.5, 1.0, 0.0)
    with pytest.raises(ValueError, match="no labelled window"):
        operating_point(np.array([0.3]), np.array([-1]))
