"""A run stopped from outside: SIGTERM (what SLURM and `kill` send) and Ctrl-C become `Interrupted`, and
the run's MLflow records say so — the run (and its sweep's parent) KILLED, any other error FAILED — before
the process exits 128 + the signal's number (docs/reliability.md).

A signal that arrives during a call to the tracking store waits for that call to end (`deferred`): an
exception raised half-way through an SQLite write could leave the store locked, and then the run could
not be marked KILLED. A second signal during the same call acts at once."""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager

from addressee import tracking
from addressee.training.trial import STATE_TAG, is_pruned


class Interrupted(BaseException):
    """SIGTERM (what SLURM and `kill` send) or SIGINT (Ctrl-C) during a run."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class _Deferral:
    """The main thread's calls to the tracking store under way (`depth`), and the signal that waits for
    their end (`pending`: its exception)."""

    depth = 0
    pending: BaseException | None = None


@contextmanager
def deferred() -> Iterator[None]:
    """A first SIGTERM or Ctrl-C during the block is raised when the block ends (a second acts at once)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _Deferral.depth += 1
    try:
        yield
    finally:
        _Deferral.depth -= 1
        if _Deferral.depth == 0 and _Deferral.pending is not None:
            pending, _Deferral.pending = _Deferral.pending, None
            raise pending


def _raise(error: BaseException) -> None:
    """Raise `error` now, or at the end of the tracking call under way (`deferred`) if it is the first."""
    if _Deferral.depth and _Deferral.pending is None:
        _Deferral.pending = error
        return
    raise error


@contextmanager
def stopped_by_signals() -> Iterator[list[int]]:
    """While the block runs, SIGTERM raises `Interrupted` and Ctrl-C is noted; yields the signals seen.
    Lightning adds its own SIGTERM handler during fit and calls this one from it."""
    seen: list[int] = []

    def on_term(signum, frame):
        seen.append(signum)
        _raise(Interrupted(signum))

    def on_int(signum, frame):
        seen.append(signum)
        _raise(KeyboardInterrupt())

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
    marked = False
    if logger and is_pruned(err):  # the study's pruner stopped it: ended on purpose, not failed
        attempt("the pruning", lambda: logger.experiment.set_tag(run_id, STATE_TAG, "PRUNED"))
        attempt("the run's status", lambda: logger.experiment.set_terminated(run_id, status="KILLED"))
        print(f"{err}: MLflow run {run_id} marked KILLED, tagged {STATE_TAG}=PRUNED", file=sys.stderr)
        return
    if logger:
        status = "KILLED" if isinstance(err, (Interrupted, KeyboardInterrupt)) else "FAILED"
        attempt("the error", lambda: logger.experiment.set_tag(run_id, "error", f"{type(err).__name__}: {err}"[:4000]))
        done = attempt("the run's status", lambda: logger.experiment.set_terminated(run_id, status=status))
        marked = done is not False  # the journaled logger says False when the call failed
    if not isinstance(err, Interrupted):
        return
    where = f"MLflow run {run_id} {'marked KILLED' if marked else 'could not be marked KILLED'}; " if logger else ""
    parent = sweep_tags.get(tracking.PARENT_TAG)
    if logger and parent:
        attempt("the sweep's status", lambda: logger.experiment.set_terminated(parent, status="KILLED"))
        where += f"its sweep's parent run {parent} too; "
    print(f"stopped by {err}: {where}nothing of this run was kept as finished", file=sys.stderr)
    raise SystemExit(128 + err.signum) from None
