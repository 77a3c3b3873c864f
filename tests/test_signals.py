"""A signal during a call to the tracking store waits for the call's end (addressee/training/signals.py):
an exception raised half-way through an SQLite write could leave the store locked, so that the run could
not be marked KILLED. The end-to-end checks (a real run killed) are in test_reliability.py."""

from __future__ import annotations

import os
import signal

import pytest

from addressee.training.journal import JournaledMLFlowLogger
from addressee.training.signals import Interrupted, deferred, record_failure, stopped_by_signals


def test_ctrl_c_during_a_tracking_call_is_raised_when_the_call_ends(tmp_path):
    logger = JournaledMLFlowLogger(tracking_uri=f"sqlite:///{tmp_path}/mlflow.db")
    finished = []

    def call():
        os.kill(os.getpid(), signal.SIGINT)
        finished.append(True)  # reached: the signal did not cut the call short

    with stopped_by_signals() as seen, pytest.raises(KeyboardInterrupt):
        logger.attempt("metrics of step 0", call)
    assert finished == [True] and seen == [signal.SIGINT]
    assert logger.error is None and logger.lost == []  # the call itself went through


def test_sigterm_during_a_tracking_call_is_raised_when_the_call_ends():
    finished = []
    with stopped_by_signals() as seen, pytest.raises(Interrupted) as raised:
        with deferred():
            os.kill(os.getpid(), signal.SIGTERM)
            finished.append(True)
    assert finished == [True] and seen == [signal.SIGTERM] and raised.value.signum == signal.SIGTERM


def test_a_second_signal_during_the_same_call_acts_at_once():
    finished = []
    with stopped_by_signals() as seen, pytest.raises(KeyboardInterrupt):
        with deferred():
            os.kill(os.getpid(), signal.SIGINT)
            os.kill(os.getpid(), signal.SIGINT)
            finished.append(True)
    assert finished == [] and seen == [signal.SIGINT, signal.SIGINT]


class Offline:
    """A logger whose every tracking call fails, as JournaledMLFlowLogger.attempt reports it."""

    experiment = None

    def attempt(self, what, call):
        return False


def test_a_run_that_could_not_be_marked_killed_is_not_said_to_be(capsys):
    with pytest.raises(SystemExit) as exited:
        record_failure(Offline(), "abc", KeyboardInterrupt(), [signal.SIGINT], {})
    assert exited.value.code == 130
    err = capsys.readouterr().err
    assert "stopped by SIGINT: MLflow run abc could not be marked KILLED" in err and "abc marked KILLED" not in err
