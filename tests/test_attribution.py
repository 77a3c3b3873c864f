"""Integrated gradients over faces and poses (Captum): completeness, determinism, the summaries' shapes
and sums, single-modality shares, the occlusions on the embeddings. The sanity checks on trained models
(planted cue, model randomisation) are in test_explain_sanity.py, so that the two files run on
different test workers."""

from __future__ import annotations

import os

import numpy as np
import pandas as pd
import pytest
import torch
from helpers import new_store
from launcher import run_python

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


@pytest.mark.slow
def test_attributions_sum_to_the_output_difference(batch):
    """Completeness: Σ attributions = f(x) − f(baseline), up to the integration error Captum reports;
    more steps, smaller error."""
    result = attribute(model("intermediate"), *batch, steps=64)
    gap = np.abs(result.delta)
    assert (gap <= 0.05 * np.abs(result.output_difference) + 1e-3).all()
    coarse = attribute(model("intermediate"), *batch, steps=4)
    assert np.abs(coarse.delta).mean() >= gap.mean()


@pytest.mark.slow
@pytest.mark.parametrize("fusion", ["intermediate", "late"])
def test_occlusions_on_the_embeddings_equal_occlusions_on_the_inputs(batch, fusion):
    """The frame, joint and modality occlusions run on the per-frame embeddings; Captum on the whole
    network's raw inputs gives the same summaries. An untrained network's early frames move its output by
    about 1e-7, the size of float32 rounding (the encoders see the frames in batches of another size), so
    shares agree to 5e-3 here; a wrong axis or baseline would be off by tenths."""
    from captum.attr import FeatureAblation, ShapleyValues

    from addressee.evaluation.attribution import _group_mask, _per_group, _share

    net = model(fusion)
    result = attribute(net, *batch, steps=2)
    with torch.no_grad():
        inputs = net.eval_transform()(*batch)
    baselines = tuple(torch.zeros_like(x) for x in inputs)
    target = torch.from_numpy(result.target)
    frames = _per_group(FeatureAblation(net).attribute(inputs, baselines=baselines, target=target,
                        feature_mask=tuple(_group_mask(x, 1, 10) for x in inputs))[0], 1).abs()  # fmt: skip
    assert np.allclose(result.frames, _share(frames, frames.sum(1, keepdim=True)).numpy(), atol=5e-3)
    joints = _per_group(FeatureAblation(lambda p: net(inputs[0], p)).attribute(inputs[1], baselines=0.0,
                        target=target, feature_mask=_group_mask(inputs[1], 3, 18)), 3).abs()  # fmt: skip
    assert np.allclose(result.keypoints, _share(joints, joints.sum(1, keepdim=True)).numpy(), atol=5e-3)
    masks = (
        torch.zeros(1, *inputs[0].shape[1:], dtype=torch.long),
        torch.ones(1, *inputs[1].shape[1:], dtype=torch.long),
    )
    phi = ShapleyValues(net).attribute(inputs, baselines=baselines, target=target, feature_mask=masks)
    phi = torch.stack([m.flatten(1)[:, 0] for m in phi], 1).abs()
    assert np.allclose(result.face_share, (phi[:, 0] / phi.sum(1)).numpy(), atol=5e-3)


@pytest.mark.slow
def test_summaries_are_shares_and_deterministic(batch):
    a = attribute(model("late"), *batch, steps=8)
    b = attribute(model("late"), *batch, steps=8)
    for name in ("face_share", "pose_share", "frames", "keypoints", "saliency", "delta"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    assert np.allclose(a.face_share + a.pose_share, 1.0)
    assert a.frames.shape == (4, 10) and np.allclose(a.frames.sum(1), 1.0)
    assert a.keypoints.shape == (4, 18) and np.allclose(a.keypoints.sum(1), 1.0)
    assert a.saliency.shape == (4, 10, 48, 48) and (a.saliency >= 0).all()
    without = attribute(model("late"), *batch, steps=8, gradients=False)  # no Integrated Gradients: the rest the same
    for name in ("target", "face_share", "pose_share", "frames", "keypoints", "output_difference"):
        assert np.array_equal(getattr(without, name), getattr(a, name)), name
    assert without.saliency is None and np.isnan(without.delta).all()


@pytest.mark.slow
@pytest.mark.parametrize(("fusion", "face", "pose"), [("face", 1.0, 0.0), ("pose", 0.0, 1.0)])
def test_a_single_modality_model_has_all_the_share(batch, fusion, face, pose):
    result = attribute(model(fusion), *batch, steps=8)
    assert np.allclose(result.face_share, face) and np.allclose(result.pose_share, pose)
    assert (result.saliency is None) == (fusion == "pose") and (result.keypoints is None) == (fusion == "face")


@pytest.mark.slow
def test_explain_cli_end_to_end(tmp_path, tiny_store):
    """`python -m addressee.explain` on a run: one row per test sequence, shares that sum to one, the
    summary's keys, the figures; a second run with the same seed writes the same table."""

    import pandas as pd

    from addressee.models.loading import untrained_run

    run = untrained_run(tmp_path / "run", "intermediate", image_size=48)
    command = ["-m", "addressee.explain", f"run={run}", "data.source=store", f"data.path={tiny_store}",
               "data.val_per_class=3", "max_sequences=6", "steps=4"]  # fmt: skip
    for out in ("a", "b"):
        done = run_python(*command, f"out={tmp_path / out}")
        assert done.returncode == 0, done.stderr[-2000:]
    table = pd.read_csv(tmp_path / "a" / "explain.csv")
    assert len(table) == 6 and np.allclose(table["face_share"] + table["pose_share"], 1.0)
    assert np.allclose(table[[f"frame_{t}" for t in range(10)]].sum(axis=1), 1.0)
    assert (tmp_path / "a" / "explain.csv").read_bytes() == (tmp_path / "b" / "explain.csv").read_bytes()
    summary = (tmp_path / "a" / "explain_summary.json").read_text()
    assert '"explain/modality/face_share"' in summary
    for figure in ("modality.png", "frames.png", "keypoints.png", "saliency.png"):
        assert (tmp_path / "a" / figure).stat().st_size > 0


@pytest.mark.slow
def test_explain_after_training_logs_to_the_run(tiny_data_overrides, tmp_path):
    """`evaluation.explain=true`: the run folder gets explain/, and its MLflow run the explain/ artifacts and
    metrics; `python -m addressee.explain run=<that folder>` finds the same run through run.json."""
    import json

    from mlflow import MlflowClient

    from addressee.config import compose
    from addressee.training.run import train

    uri, run = new_store(tmp_path / "mlflow.db"), tmp_path / "run"
    overrides = [*tiny_data_overrides, "fusion=pose", "trainer.max_epochs=1", f"logger.tracking_uri={uri}",
                 f"logger.artifact_location={tmp_path}/artifacts", f"output_dir={run}", "evaluation.explain=true",
                 "evaluation.explain_args.steps=2", "evaluation.explain_args.max_sequences=5"]  # fmt: skip
    train(compose(overrides))
    record = json.loads((run / "run.json").read_text())
    client = MlflowClient(uri)
    logged = client.get_run(record["run_id"])
    assert logged.info.status == "FINISHED"
    assert logged.data.metrics["explain/modality/face_share"] == 0.0  # a pose-only model
    assert "explain/keypoints/l_wrist" in logged.data.metrics
    assert {a.path for a in client.list_artifacts(record["run_id"], "explain")} >= {
        "explain/explain.csv",
        "explain/explain_summary.json",
        "explain/frames.png",
    }
    assert len(pd.read_csv(run / "explain" / "explain.csv")) == 5
    done = run_python(
        "-m",
        "addressee.explain",
        f"run={run}",
        "steps=2",
        "max_sequences=3",
        f"out={tmp_path / 'again'}",
        env={k: v for k, v in os.environ.items() if k != "MLFLOW_TRACKING_URI"},
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert f"logged to MLflow run {record['run_id']}" in done.stdout


@pytest.mark.slow
@pytest.mark.parametrize(("fusion", "head"), [("late", "binary"), ("face", "binary"), ("pose", "three_class")])
def test_every_fusion_and_head_explains(tiny_store, tmp_path, fusion, head):
    """The command runs for every fusion × head (intermediate three-class is the end-to-end test above)."""
    from addressee.config import compose
    from addressee.explain import explain
    from addressee.models.loading import untrained_run

    run = untrained_run(tmp_path / "run", fusion, head=head, image_size=48)
    cfg = compose([f"run={run}", "data.source=store", f"data.path={tiny_store}", "data.val_per_class=3",
                   "steps=2", "max_sequences=4", f"out={tmp_path / 'x'}", "log=false"], "explain")  # fmt: skip
    summary = explain(cfg)
    table = pd.read_csv(tmp_path / "x" / "explain.csv")
    assert len(table) == 4 and set(table["label"]) <= set(("ADDRESSED", "NOT_ADDRESSED", "ROBOT", "LEFT", "RIGHT"))
    expected = {"face": 1.0, "pose": 0.0}.get(fusion)
    if expected is not None:
        assert summary["metrics"]["explain/modality/face_share"] == expected
    assert (tmp_path / "x" / "keypoints.png").exists() == (fusion != "face")
    assert (tmp_path / "x" / "saliency.png").exists() == (fusion != "pose")
