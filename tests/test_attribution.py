"""Integrated gradients over faces and poses (Captum): completeness, determinism, the summaries' shapes
and sums, single-modality shares."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from addressee.data.store import SequenceStore
from addressee.evaluation.attribution import attribute
from addressee.models import build_model


@pytest.fixture(scope="module")
def batch(tiny_store):
    faces, poses = SequenceStore(tiny_store).take(np.arange(4))
    return torch.from_numpy(np.ascontiguousarray(faces)), torch.from_numpy(np.ascontiguousarray(poses))


def model(fusion: str, seed: int = 0):
    torch.manual_seed(seed)
    return build_model(fusion, "three_class", image_size=48).eval()


def test_attributions_sum_to_the_output_difference(batch):
    """Completeness: Σ attributions = f(x) − f(baseline), up to the integration error Captum reports;
    more steps, smaller error."""
    result = attribute(model("intermediate"), *batch, steps=64)
    gap = np.abs(result.delta)
    assert (gap <= 0.05 * np.abs(result.output_difference) + 1e-3).all()
    coarse = attribute(model("intermediate"), *batch, steps=4)
    assert np.abs(coarse.delta).mean() >= gap.mean()


def test_summaries_are_shares_and_deterministic(batch):
    a = attribute(model("late"), *batch, steps=8)
    b = attribute(model("late"), *batch, steps=8)
    for name in ("face_share", "pose_share", "frames", "keypoints", "saliency", "delta"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    assert np.allclose(a.face_share + a.pose_share, 1.0)
    assert a.frames.shape == (4, 10) and np.allclose(a.frames.sum(1), 1.0)
    assert a.keypoints.shape == (4, 18) and np.allclose(a.keypoints.sum(1), 1.0)
    assert a.saliency.shape == (4, 10, 48, 48) and (a.saliency >= 0).all()


@pytest.mark.parametrize(("fusion", "face", "pose"), [("face", 1.0, 0.0), ("pose", 0.0, 1.0)])
def test_a_single_modality_model_has_all_the_share(batch, fusion, face, pose):
    result = attribute(model(fusion), *batch, steps=8)
    assert np.allclose(result.face_share, face) and np.allclose(result.pose_share, pose)
    assert (result.saliency is None) == (fusion == "pose") and (result.keypoints is None) == (fusion == "face")


def test_explain_cli_end_to_end(tmp_path, tiny_store):
    """`python -m addressee.explain` on a run: one row per test sequence, shares that sum to one, the
    summary's keys, the figures; a second run with the same seed writes the same table."""
    import subprocess
    import sys

    import pandas as pd

    from addressee.serving.model import untrained_run

    run = untrained_run(tmp_path / "run", "intermediate", image_size=48)
    command = [sys.executable, "-m", "addressee.explain", f"run={run}", "data.source=store", f"data.path={tiny_store}",
               "data.val_per_class=3", "max_sequences=6", "steps=4"]  # fmt: skip
    for out in ("a", "b"):
        done = subprocess.run([*command, f"out={tmp_path / out}"], capture_output=True, text=True)
        assert done.returncode == 0, done.stderr[-2000:]
    table = pd.read_csv(tmp_path / "a" / "explain.csv")
    assert len(table) == 6 and np.allclose(table["face_share"] + table["pose_share"], 1.0)
    assert np.allclose(table[[f"frame_{t}" for t in range(10)]].sum(axis=1), 1.0)
    assert (tmp_path / "a" / "explain.csv").read_bytes() == (tmp_path / "b" / "explain.csv").read_bytes()
    summary = (tmp_path / "a" / "explain_summary.json").read_text()
    assert '"explain/modality/face_share"' in summary
    for figure in ("modality.png", "frames.png", "keypoints.png", "saliency.png"):
        assert (tmp_path / "a" / figure).stat().st_size > 0
