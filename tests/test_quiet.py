"""A short training's output holds none of the third-party noise `addressee.training.quiet` filters, and
keeps the warnings that are the user's concern."""

from __future__ import annotations

import pytest
from helpers import FAST_POSE, run_train


@pytest.mark.slow
def test_a_training_prints_no_advertisement_and_no_lightning_deprecation(tiny_data_overrides, tmp_path):
    result = run_train(*tiny_data_overrides, *FAST_POSE, "logger=none", f"output_dir={tmp_path / 'run'}")
    assert result.returncode == 0, result.stderr[-3000:]
    output = result.stdout + result.stderr
    assert "results — pose fusion" in output  # it trained and printed its scores
    assert "💡" not in output and "litlogger" not in output and "litmodels" not in output
    assert "LeafSpec" not in output and "is deprecated" not in output
    # Lightning's other rank-zero lines, which say what the run's own settings do, pass the same filter
    assert "`Trainer(limit_val_batches=1)` was configured so 1 batch will be used" in output
