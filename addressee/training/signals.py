"""A run stopped from outside: SIGTERM (what SLURM and `kill` send) and Ctrl-C become `Interrupted`, and
the run's MLflow records say so — the run (and its sweep's parent) KILLED, any other error FAILED — before
the process exits 128 + the signal's number (docs/reliability.md)."""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager

from addressee import tracking


class Interrupted(BaseException):
    """SIGTERM (what SLURM and `kill` send) or SIGINT (Ctrl-C) during a run."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@contextmanager
def stopped_by_signals() -> Iterator[list[int]]:
    """While the block runs, SIGTERM raises `Interrupted` and Ctrl-C is noted; yields the signals seen.
    Lightning adds its own SIGTERM handler during fit and calls this one from it."""
    seen: list[int] = []

    def on_term(signum, frame):
        seen.append(signum)
        raise Interrupted(signum)

    def on_int(signum, frame):
        seen.append(signum)
        raise KeyboardInterrupt

    if threading.current_thread() is not threading.main_thread():  # signals reach the main thread only
        yield seen
        return
    previous = signal.signal(signal.SIGTERM, on_term), signal.signal(signal.SIGINT, on_int)
    try:
        yield seen
    finally:
        signal.signal(signal.SIGTERM, previous[0])
        signal.signal(signal.SIGINT, previous[1])


def record_failure(logger, run_id: str | None, caught: BaseException, stopped: list[int], sweep_tags: dict) -> None:
    """Mark the run KILLED (a signal, Ctrl-C) or FAILED (anything else) with its error; after a signal, the
    sweep's parent is KILLED too (a rerun of the sweep redoes what did not finish) and the process exits
    128 + the signal's number. Otherwise the caller re-raises."""
    err = Interrupted(stopped[0]) if stopped else caught  # Lightning turns Ctrl-C into SystemExit(1)
    # a server that went away must not hide the error: these calls fail quietly once off-line
    attempt = getattr(logger, "attempt", lambda what, call: call())
    if logger:
        status = "KILLED" if isinstance(err, (Interrupted, KeyboardInterrupt)) else "FAILED"
        attempt("the error", lambda: logger.experiment.set_tag(run_id, "error", f"{type(err).__name__}: {err}"[:4000]))
        attempt("the run's status", lambda: logger.experiment.set_terminated(run_id, status=status))
    if not isinstance(err, Interrupted):
        return
    where = f"MLflow run {run_id} marked KILLED; " if logger else ""
    parent = sweep_tags.get(tracking.PARENT_TAG)
    if logger and parent:
        attempt("the sweep's status", lambda: logger.experiment.set_terminated(parent, status="KILLED"))
        where += f"its sweep's parent run {parent} too; "
    print(f"stopped by {err}: {where}nothing of this run was kept as finished", file=sys.stderr)
    raise SystemExit(128 + err.signum) from None
