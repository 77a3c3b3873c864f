"""A short training's output holds none of the third-party noise `addressee.training.quiet` filters, and
keeps the warnings that are the user's concern."""

from __future__ import annotations

import pytest
from helpers import FAST, run_train


@pytest.mark.slow
def test_the_quickstart_prints_no_advertisement_and_no_lightning_deprecation(tiny_data_overrides, tmp_path):
    """`make train`'s experiment (its trainer, the CPU fast path, included) on the tiny corpus, logged to
    MLflow as the quickstart is; only the corpus and the length differ."""
    env = {"MLFLOW_TRACKING_URI": f"sqlite:///{tmp_path}/mlflow.db"}
    overrides = ["experiment=quickstart", *tiny_data_overrides, *FAST, f"output_dir={tmp_path / 'run'}"]
    result = run_train(*overrides, env=env)
    assert result.returncode == 0, result.stderr[-3000:]
    output = result.stdout + result.stderr
    assert "results — intermediate fusion" in output  # it trained and printed its scores
    assert "💡" not in output and "litlogger" not in output and "litmodels" not in output
    assert "LeafSpec" not in output and "is deprecated" not in output
    # Lightning's other rank-zero lines, which say what the run's own settings do, pass the same filter
    assert "`Trainer(limit_val_batches=1)` was configured so 1 batch will be used" in output
