"""method §8 scores from a predictions table, with torchmetrics; keys as method §10.

The predictions table (also the `predictions.csv` artifact) has one row per test sequence:
`slot, speaker, utterance, position, label, prediction, prob_<CLASS>…` — every score below can be
recomputed from it.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import torch
from torchmetrics.functional.classification import (
    binary_specificity,
    multiclass_confusion_matrix,
    multiclass_f1_score,
    multiclass_precision,
    multiclass_recall,
)

from addressee.evaluation.keys import BUCKETS, CLASS_METRICS, SPECIFICITY, bucket_key, class_key, level_key
from addressee.evaluation.vote import ballots, winner

UTTERANCE_KEY = ["slot", "utterance"]


def predictions_table(
    log_probs: torch.Tensor, info: dict[str, torch.Tensor], classes: tuple[str, ...], slot_names, speaker_names
) -> pd.DataFrame:
    """log-probabilities [N, C] and the batch metadata → the predictions table."""
    probs = log_probs.float().exp().numpy()
    table = pd.DataFrame(
        {
            "slot": np.asarray(slot_names, dtype=object)[info["slot"].numpy()],
            "speaker": np.asarray(speaker_names, dtype=object)[info["speaker"].numpy()],
            "utterance": info["utterance"].numpy(),
            "position": info["position"].numpy(),
            "label": np.asarray(classes, dtype=object)[info["label"].numpy()],
            "prediction": np.asarray(classes, dtype=object)[probs.argmax(axis=1)],
        }
    )
    for i, name in enumerate(classes):
        table[f"prob_{name}"] = probs[:, i]
    return table


def vote(
    table: pd.DataFrame, classes: tuple[str, ...], first: int | None = None, min_sequences: int = 1
) -> pd.DataFrame:
    """method §8 utterance vote (`vote.ballots`, `vote.winner`) per utterance of a predictions table.
    `first`: vote over the first `first` sequences only; `min_sequences`: keep utterances with at least
    that many sequences. One row per utterance."""
    sizes = table.groupby(UTTERANCE_KEY)["position"].transform("size")
    voters = table[(sizes >= min_sequences) & ((table["position"] < first) if first is not None else True)]
    cast = ballots(voters[[f"prob_{c}" for c in classes]].to_numpy())
    totals = pd.DataFrame(cast, index=voters.index).groupby([voters["slot"], voters["utterance"]]).sum()
    labels = voters.groupby(UTTERANCE_KEY)["label"].first()
    return pd.DataFrame(
        {
            "label": labels.to_numpy(),
            "prediction": np.asarray(classes, dtype=object)[winner(totals.to_numpy())],
        },
        index=labels.index,
    )


def _encode(names: pd.Series, classes: tuple[str, ...]) -> torch.Tensor:
    index = {c: i for i, c in enumerate(classes)}
    return torch.tensor([index[n] for n in names], dtype=torch.long)


def f1_weighted(labels: pd.Series, predictions: pd.Series, classes: tuple[str, ...]) -> float:
    """Support-weighted F1 (scikit-learn's `average="weighted"`)."""
    target, preds = _encode(labels, classes), _encode(predictions, classes)
    return float(multiclass_f1_score(preds, target, num_classes=len(classes), average="weighted"))


def confusion(labels: pd.Series, predictions: pd.Series, classes: tuple[str, ...]) -> np.ndarray:
    """[C, C] counts, rows = true class."""
    target, preds = _encode(labels, classes), _encode(predictions, classes)
    return multiclass_confusion_matrix(preds, target, num_classes=len(classes)).numpy()


def score(table: pd.DataFrame, classes: tuple[str, ...]) -> dict[str, float]:
    """Every method §8 score of one fold, under the method §10 metric keys (fractions in [0, 1])."""
    out: dict[str, float] = {}
    levels = {"sequence": table, "utterance": vote(table, classes), "first": table[table["position"] == 0]}
    for level, rows in levels.items():
        out[level_key(level)] = f1_weighted(rows["label"], rows["prediction"], classes)
        out[level_key(level, "acc")] = float((rows["label"] == rows["prediction"]).mean())
        out[level_key(level, "n")] = float(len(rows))
    target, preds = _encode(table["label"], classes), _encode(table["prediction"], classes)
    functions = {"precision": multiclass_precision, "recall": multiclass_recall, "f1": multiclass_f1_score}
    per_class = {m: functions[m](preds, target, num_classes=len(classes), average=None) for m in CLASS_METRICS}
    for i, name in enumerate(classes):
        for metric, values in per_class.items():
            out[class_key(name, metric)] = float(values[i])
    if classes == ("ADDRESSED", "NOT_ADDRESSED"):
        # method §8: ADDRESSED is the positive class (index 0), so flip the indices for torchmetrics.
        out[SPECIFICITY] = float(binary_specificity((preds == 0).long(), (target == 0).long()))
    for bucket, first, min_sequences in BUCKETS:
        voted = vote(table, classes, first=first, min_sequences=min_sequences)
        out[bucket_key(bucket, "n")] = float(len(voted))
        if len(voted):  # a tiny test set may have no utterance of 3 sequences: no score, not a zero
            out[bucket_key(bucket)] = f1_weighted(voted["label"], voted["prediction"], classes)
    return out
