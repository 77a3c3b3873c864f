"""Config composition and the one tracking-URI resolver."""

from __future__ import annotations

import pytest
from launcher import run_python

from addressee import tracking
from addressee.config import compose
from addressee.paths import PROJECT_DIR


def test_sweep_group_with_and_without_plus():
    with_plus, without = compose(["+sweep=exp1"]), compose(["sweep=exp1"])
    assert with_plus == without and without.sweep.name == "exp1" and compose([]).sweep.name is None


def test_earlier_spellings_still_work(capsys):
    old = compose(
        [
            "data.image_size=64",
            "data.augment.pose_shift=false",
            "stopping.rule=lightning",
            "stopping.patience=3",
            "checkpoint.test_weights=best",
            "logger.experiment=other",
        ]
    )
    new = compose(
        [
            "input.image_size=64",
            "input.pose_shift=false",
            "callbacks/stopping=lightning",
            "callbacks.stopping.patience=3",
            "callbacks/checkpoint=best",
            "logger.experiment_name=other",
        ]
    )
    assert old == new and new.input.image_size == 64 and new.callbacks.stopping.patience == 3
    assert "note: data.image_size=64 is now written input.image_size=64" in capsys.readouterr().err


def test_groups_build_from_targets():
    cfg = compose(["callbacks/stopping=lightning", "callbacks/checkpoint=best", "optim=reference_late"])
    assert cfg.callbacks.stopping._target_ == "lightning.pytorch.callbacks.EarlyStopping"
    assert cfg.callbacks.checkpoint.monitor == "val/loss" and list(cfg.optim.frozen) == ["fusion", "head"]
    assert cfg.data._target_.endswith("AddresseeDataModule") and cfg.input._target_.endswith("InputTransform")
    assert "_target_" not in compose(["logger=none"]).logger


@pytest.mark.slow
def test_tracking_uri_env_wins_over_config(monkeypatch, tmp_path):
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    monkeypatch.setenv("ADDRESSEE_OUTPUTS", str(tmp_path))
    assert tracking.resolve_uri(None) == f"sqlite:///{tmp_path / 'mlflow.db'}"
    assert tracking.resolve_uri("http://127.0.0.1:1") == "http://127.0.0.1:1"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", "sqlite:///elsewhere/db.sqlite")
    assert tracking.resolve_uri("http://127.0.0.1:1") == "sqlite:///elsewhere/db.sqlite"
    printed = run_python("-m", "addressee.tracking", "uri", check=True).stdout.strip()
    assert printed == "sqlite:///elsewhere/db.sqlite"


def test_reports_show_project_databases_relative():
    inside = f"sqlite:///{PROJECT_DIR / 'outputs' / 'mlflow.db'}"
    assert tracking.display_uri(inside) == "sqlite:///outputs/mlflow.db"
    assert tracking.display_uri("http://host:5000") == "http://host:5000"


def test_the_cpu_fast_and_gpu_presets_compose():
    from addressee.training.build import build_module

    fast = compose(["trainer=cpu_fast", "input.image_size=64"])
    assert fast.trainer.precision == "bf16-mixed" and fast.trainer.channels_last
    assert build_module(fast).net.face_encoder.channels_last
    paper = compose(["experiment=paper"])
    assert paper.trainer.precision == "32-true" and not paper.trainer.channels_last  # the paper's numerics
    gpu = compose(["trainer=gpu"])
    assert gpu.trainer.accelerator == "gpu" and gpu.trainer.precision == "bf16-mixed"
