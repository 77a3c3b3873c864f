"""A short training's output holds none of the third-party noise `addressee.training.quiet` filters, and
keeps the warnings that are the user's concern."""

from __future__ import annotations

import pytest
from helpers import ONE_SHORT_EPOCH, run_train


@pytest.mark.slow
def test_the_quickstart_prints_no_advertisement_and_no_lightning_deprecation(tiny_data_overrides, tmp_path):
    """`make train`'s experiment (its trainer, the CPU fast path, included) on the tiny corpus, logged to
    MLflow with its model as the quickstart is; the corpus, the length and the network (the pose-only
    one: small weights to log) differ."""
    env = {"MLFLOW_TRACKING_URI": f"sqlite:///{tmp_path}/mlflow.db"}
    overrides = ["experiment=quickstart", *tiny_data_overrides, *ONE_SHORT_EPOCH, "fusion=pose"]
    overrides.append(f"output_dir={tmp_path / 'run'}")
    result = run_train(*overrides, env=env)
    assert result.returncode == 0, result.stderr[-3000:]
    output = result.stdout + result.stderr
    assert "results — pose fusion" in output and "MLflow model: models:/" in output  # trained, logged its model
    assert "Add type hints" not in output and "CloudPickle" not in output and "Downloading artifacts" not in output
    assert "💡" not in output and "litlogger" not in output and "litmodels" not in output
    assert "LeafSpec" not in output and "is deprecated" not in output
    # Lightning's other rank-zero lines, which say what the run's own settings do, pass the same filter
    assert "`Trainer(limit_val_batches=1)` was configured so 1 batch will be used" in output
