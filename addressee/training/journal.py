"""An MLflow logger that a failing tracking server cannot stop: every metric is also journaled into the
run folder (`metrics.jsonl`), and the first call that fails takes the run off-line — it finishes, writes
all its results to its folder, and says at the end what MLflow did not receive. `python -m
addressee.tracking sync RUN_FOLDER` logs it afterwards (`sync.py`, docs/reliability.md). Beside the
journal, `run.json` records which MLflow run holds the folder."""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from lightning.pytorch.loggers import MLFlowLogger
from lightning.pytorch.utilities import rank_zero_only

from addressee.errors import AddresseeError, first_line
from addressee.files import atomic_write_text
from addressee.training.signals import deferred

JOURNAL = "metrics.jsonl"  # one line per logging call: {"step", "timestamp", "metrics": {key: value}}


class JournaledMLFlowLogger(MLFlowLogger):
    """Lightning's MLFlowLogger, kept going when the tracking server goes away (module docstring)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.journal: Path | None = None
        self.lost: list[str] = []  # what could not be logged, in order
        self.error: str | None = None  # the first failure; the run is off-line from then on

    def keep_journal(self, folder: Path) -> None:
        self.journal = Path(folder) / JOURNAL

    def attempt(self, what: str, call: Callable[[], object]) -> bool:
        """Run one MLflow call; False (and noted in `lost`) when it fails or the run is already off-line."""
        if self.error is not None:
            self.lost.append(what)
            return False
        try:
            with deferred():  # a signal waits for the call's end: a write cut half-way can lock the store
                call()
            return True
        except Exception as err:  # the server went away: connection, HTTP and MLflow errors alike
            self.error = f"{type(err).__name__}: {first_line(err, 200)}"
            self.lost.append(what)
            print(f"MLflow: {what} could not be logged ({self.error}); the run goes on off-line", file=sys.stderr)
            return False

    @rank_zero_only
    def log_metrics(self, metrics: Mapping[str, float], step: int | None = None) -> None:
        if self.journal is not None:
            line = {"step": step or 0, "timestamp": int(time.time() * 1000), "metrics": dict(metrics)}
            with open(self.journal, "a") as f:
                f.write(json.dumps(line, default=float) + "\n")
        self.attempt(f"metrics of step {step or 0}", lambda: MLFlowLogger.log_metrics(self, metrics, step))

    @rank_zero_only
    def log_hyperparams(self, params) -> None:
        self.attempt("params", lambda: MLFlowLogger.log_hyperparams(self, params))

    @rank_zero_only
    def finalize(self, status: str = "success") -> None:
        self.attempt(f"the run's status ({status})", lambda: MLFlowLogger.finalize(self, status))

    def summary(self, folder: Path) -> str | None:
        """One line for the end of the run when something was not logged, else None."""
        if not self.lost:
            return None
        return (
            f"MLflow: {len(self.lost)} logging calls did not reach {self._tracking_uri} ({self.error}); the run "
            f"folder holds everything: log it with  python -m addressee.tracking sync {folder}"
        )


RUN_RECORD = "run.json"  # in a run folder: the MLflow run it was logged to


def write_run_record(
    folder: Path,
    run_id: str,
    tracking_uri: str,
    experiment_id: str,
    tags: dict | None = None,
    params: dict | None = None,
) -> None:
    """Note in a run folder which MLflow run holds it, with its tags and params: later commands log to it
    (explain), or log the whole folder again (`sync`)."""
    record = {"run_id": run_id, "tracking_uri": tracking_uri, "experiment_id": experiment_id,
              "tags": {k: str(v) for k, v in (tags or {}).items()},
              "params": {k: str(v)[:250] for k, v in (params or {}).items()}}  # fmt: skip
    atomic_write_text(folder / RUN_RECORD, json.dumps(record, indent=2) + "\n")


def read_run_record(folder: Path) -> dict | None:
    """The record `write_run_record` left in `folder`, or None (a run trained with logger=none)."""
    path = Path(folder) / RUN_RECORD
    if not path.is_file():
        return None
    try:
        record = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise AddresseeError(path, f"is not valid JSON ({err})") from None
    if not isinstance(record, dict) or not {"run_id", "tracking_uri"} <= set(record):
        raise AddresseeError(path, "is not a run record: it lacks run_id or tracking_uri")
    return record
