"""Difficulty check: logistic regression on each sequence's mean pose, one fold.

    python benchmarks/baseline_pose_lr.py [Hydra overrides, e.g. fold=3 data=store data.path=DIR]

A non-deep baseline far above chance means the corpus carries the cue; above ~0.85 weighted F1 it would
be too easy to tell models apart. Two feature sets: raw mean pose (keeps the speaker's absolute
position, the cue the pose shift removes in training) and neck-centred mean pose.
"""

from __future__ import annotations

import sys

import numpy as np
from sklearn.linear_model import LogisticRegression
from sklearn.metrics import f1_score
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from addressee.config import compose
from addressee.training.build import build_datamodule


def features(poses: np.ndarray, centred: bool) -> np.ndarray:
    """poses [N, 10, 18, 3] → mean over frames [N, 54]; centred: x, y relative to the neck."""
    p = poses.copy()
    if centred:
        neck = p[:, :, 1:2, :2]
        detected = p[..., 2:] > 0
        p[..., :2] = np.where(detected, p[..., :2] - neck, 0.0)
    return p.mean(axis=1).reshape(len(p), -1)


def main(overrides: list[str]) -> None:
    cfg = compose(overrides)
    dm = build_datamodule(cfg, quiet=True)
    dm.setup()
    train, test = dm.sets["train"], dm.sets["test"]
    for centred in (False, True):
        model = make_pipeline(StandardScaler(), LogisticRegression(max_iter=2000))
        model.fit(features(train.poses.numpy(), centred), train.labels.numpy())
        predicted = model.predict(features(test.poses.numpy(), centred))
        f1 = f1_score(test.labels.numpy(), predicted, average="weighted")
        name = "neck-centred" if centred else "raw"
        print(
            f"fold {dm.fold} {dm.labeling}: logistic regression on mean pose ({name}): weighted F1 {f1:.3f} "
            f"on {len(test)} test sequences"
        )


if __name__ == "__main__":
    main(sys.argv[1:])
