"""An MLflow logger that a failing tracking server cannot stop: every metric is also journaled into the
run folder (`metrics.jsonl`), and the first call that fails takes the run off-line — it finishes, writes
all its results to its folder, and says at the end what MLflow did not receive. `python -m
addressee.tracking sync RUN_FOLDER` logs it afterwards (docs/reliability.md)."""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path

from lightning.pytorch.loggers import MLFlowLogger
from lightning.pytorch.utilities import rank_zero_only

from addressee.errors import first_line
from addressee.tracking import JOURNAL  # one line per logging call: {"step", "timestamp", "metrics": {key: value}}


class JournaledMLFlowLogger(MLFlowLogger):
    """Lightning's MLFlowLogger, kept going when the tracking server goes away (module docstring)."""

    def __init__(self, *args, **kwargs):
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
