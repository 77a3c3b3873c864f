"""The sweep tests' driver (tests/test_sweeps.py, tests/test_sweep_launchers.py): `python train.py -m …`
on the tiny corpus against an MLflow database of its own, and the metric keys every run of a sweep logs."""

from __future__ import annotations

import os
import subprocess

from helpers import FAST, new_store, run_train, train_command
from launcher import run_python
from mlflow import MlflowClient

from addressee.paths import PROJECT_DIR
from addressee.training import sweep_runs

STABLE_TEST_KEYS = [
    "test/sequence/f1_weighted",
    "test/utterance/f1_weighted",
    "test/first/f1_weighted",
    *[f"test/incremental/{b}/f1_weighted" for b in ("0.8s", "1.6s", "2.4s", "over2.4s")],
    *[f"test/sequence/{c}/{m}" for c in ("ROBOT", "LEFT", "RIGHT") for m in ("precision", "recall", "f1")],
]


class Sweeper:
    """Runs `python train.py -m sweep=exp1 …` on the tiny corpus against its own MLflow database."""

    def __init__(self, root, data_overrides):
        self.root = root
        self.uri = new_store(root / "mlflow.db")
        self.env = {**os.environ, "MLFLOW_TRACKING_URI": self.uri, "ADDRESSEE_OUTPUTS": str(root)}
        self.base = [*data_overrides, *FAST, f"logger.artifact_location={root}/artifacts"]
        self.base += ["trainer.enable_progress_bar=false", "trainer.log_every_n_steps=1"]

    def overrides(self, *overrides: str) -> list[str]:
        sweep = [] if any(o.startswith(("+sweep=", "sweep=")) for o in overrides) else ["sweep=exp1"]
        return [*sweep, *self.base, *overrides]

    def command(self, *overrides: str) -> list[str]:
        return train_command(*self.overrides(*overrides), multirun=True)

    def run(self, *overrides: str) -> subprocess.CompletedProcess:
        return run_train(*self.overrides(*overrides), multirun=True, env=self.env, cwd=self.root, timeout=900)

    def report(self, *args: str) -> subprocess.CompletedProcess:
        return run_python("-m", "addressee.report", *args, env=self.env, cwd=PROJECT_DIR, timeout=300)

    def children(self, name: str):
        client = MlflowClient(self.uri)
        exp = client.get_experiment_by_name("addressee")
        parent = sweep_runs.find_parent(client, exp.experiment_id, name)
        return client, parent, sweep_runs.children(client, exp.experiment_id, parent.info.run_id)
