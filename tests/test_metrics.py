from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from addressee.evaluation.metrics import f1_weighted, score, vote

CLASSES = ("ROBOT", "LEFT", "RIGHT")


def table(rows):
    """rows: (slot, utterance, position, label, probs)"""
    out = pd.DataFrame(
        [{"slot": s, "speaker": "x", "utterance": u, "position": p, "label": lab} for s, u, p, lab, _ in rows]
    )
    probs = np.array([r[4] for r in rows], dtype=float)
    out["prediction"] = np.asarray(CLASSES, dtype=object)[probs.argmax(axis=1)]
    for i, c in enumerate(CLASSES):
        out[f"prob_{c}"] = probs[:, i]
    return out


# s0/1 (3 sequences, ROBOT): ROBOT 0.8 against two weak LEFT votes, 0.4 + 0.45 = 0.85 → LEFT
# s0/2 (1 sequence, LEFT): → ROBOT;  s0/3 (2 sequences, RIGHT): RIGHT 0.9 against ROBOT 0.5 → RIGHT
# s1/1 is another utterance than s0/1: utterances are keyed by (slot, utterance).
ROWS = [
    ("s0", 1, 0, "ROBOT", [0.80, 0.10, 0.10]),
    ("s0", 1, 1, "ROBOT", [0.30, 0.40, 0.30]),
    ("s0", 1, 2, "ROBOT", [0.25, 0.45, 0.30]),
    ("s0", 2, 0, "LEFT", [0.60, 0.30, 0.10]),
    ("s0", 3, 0, "RIGHT", [0.05, 0.05, 0.90]),
    ("s0", 3, 1, "RIGHT", [0.50, 0.20, 0.30]),
    ("s1", 1, 0, "LEFT", [0.20, 0.70, 0.10]),
]


def test_utterance_vote_by_hand():
    voted = vote(table(ROWS), CLASSES)
    assert voted["prediction"].to_dict() == {
        ("s0", 1): "LEFT",
        ("s0", 2): "ROBOT",
        ("s0", 3): "RIGHT",
        ("s1", 1): "LEFT",
    }
    assert voted["label"].to_dict()[("s0", 1)] == "ROBOT"


def test_incremental_buckets_by_hand():
    t = table(ROWS)
    first = vote(t, CLASSES, first=1)
    assert first["prediction"].tolist() == ["ROBOT", "ROBOT", "RIGHT", "LEFT"]
    two = vote(t, CLASSES, first=2, min_sequences=2)  # utterances with ≥ 2 sequences: s0/1 and s0/3
    assert two.index.tolist() == [("s0", 1), ("s0", 3)]
    assert two["prediction"].tolist() == ["ROBOT", "RIGHT"]  # s0/1: ROBOT 0.8 beats LEFT 0.4
    three = vote(t, CLASSES, first=3, min_sequences=3)
    assert three.index.tolist() == [("s0", 1)] and three["prediction"].tolist() == ["LEFT"]  # 0.85 > 0.8
    s = score(t, CLASSES)
    assert s["test/incremental/1.6s/n"] == 2 and s["test/incremental/2.4s/n"] == 1
    assert s["test/incremental/2.4s/f1_weighted"] == 0.0  # its only utterance is wrong
    assert s["test/incremental/1.6s/f1_weighted"] == 1.0
    # first-sequence level = the 0.8 s bucket
    assert s["test/first/f1_weighted"] == s["test/incremental/0.8s/f1_weighted"]
    assert s["test/sequence/n"] == 7 and s["test/utterance/n"] == 4


@pytest.mark.parametrize("seed", range(5))
def test_weighted_f1_matches_sklearn(seed):
    from sklearn.metrics import f1_score  # here: every worker collects every file, and this import takes ~1 s

    rng = np.random.default_rng(seed)
    n = int(rng.integers(5, 200))
    labels = pd.Series(rng.choice(CLASSES, n, p=[0.5, 0.3, 0.2]))
    predictions = pd.Series(rng.choice(CLASSES, n))
    expected = f1_score(labels, predictions, average="weighted", labels=list(CLASSES), zero_division=0)
    assert f1_weighted(labels, predictions, CLASSES) == pytest.approx(expected, abs=1e-6)


def test_per_class_and_binary_specificity():
    classes = ("ADDRESSED", "NOT_ADDRESSED")
    a, n = classes
    rows = pd.DataFrame(
        {
            "slot": "s",
            "speaker": "x",
            "utterance": range(6),
            "position": 0,
            "label": [a, a, a, a, n, n],
            "prediction": [a, a, a, n, a, n],
        }
    )
    rows["prob_ADDRESSED"] = np.where(rows["prediction"] == a, 0.8, 0.2)
    rows["prob_NOT_ADDRESSED"] = 1 - rows["prob_ADDRESSED"]
    s = score(rows, classes)
    # ADDRESSED positive: TP 3, FN 1, FP 1, TN 1 (with NOT_ADDRESSED positive, specificity would be 3/4)
    assert s["test/sequence/ADDRESSED/precision"] == pytest.approx(3 / 4)
    assert s["test/sequence/ADDRESSED/recall"] == pytest.approx(3 / 4)
    assert s["test/sequence/specificity"] == pytest.approx(1 / 2)
    assert s["test/sequence/NOT_ADDRESSED/recall"] == pytest.approx(1 / 2)


@pytest.mark.parametrize("seed", [0, 1])
def test_running_vote_gives_the_offline_vote_after_every_sequence(seed):
    """The streaming vote (one `RunningVote` per utterance, fed window by window) and the offline vote over
    a predictions table share one NumPy core: after k sequences both give the same class."""
    from addressee.evaluation.vote import RunningVote

    rng = np.random.default_rng(seed)
    rows = []
    for utterance in range(40):
        label = CLASSES[utterance % 3]
        for position in range(int(rng.integers(1, 6))):
            rows.append(("s0", utterance, position, label, rng.dirichlet(np.ones(3))))
    frame = table(rows)
    for first in (1, 2, 3, None):
        offline = vote(frame, CLASSES, first=first)["prediction"].to_dict()
        for utterance, group in frame.groupby("utterance"):
            running = RunningVote(len(CLASSES))
            probs = group[[f"prob_{c}" for c in CLASSES]].to_numpy()
            for probs_so_far in probs[:first]:
                answer = running.add(probs_so_far)
            assert CLASSES[answer] == offline[("s0", utterance)]
