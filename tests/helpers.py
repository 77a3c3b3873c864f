"""What the tests share (docs/testing.md): the overrides of a short training run, the `python train.py`
command, waiting on a condition with a deadline that fails the test, and two made-up people for the
streaming tests. Fixtures live in conftest.py."""

from __future__ import annotations

import atexit
import functools
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import numpy as np
import psutil
import pytest
from launcher import run_python

from addressee.paths import PROJECT_DIR

#: One short epoch: two training batches and one validation batch (seconds on the tiny corpus).
ONE_SHORT_EPOCH = ["trainer.max_epochs=1", "trainer.limit_train_batches=2", "trainer.limit_val_batches=1"]
#: A short run of the paper's model that writes no weights, on 48-pixel faces: the architecture at the size
#: the paper's 160 would make it costs about 20 s more a run on one core, for nothing these tests check
#: (test_train.py's `hydra_run` trains it at 160).
FAST = [*ONE_SHORT_EPOCH, "checkpoint.save=false", "input.image_size=48"]
#: A short run of the pose-only network, the smallest, with its weights kept (weights.pt, an MLflow model).
FAST_POSE = ["fusion=pose", *ONE_SHORT_EPOCH]

T = TypeVar("T")


def train_command(*overrides: str, multirun: bool = False) -> list[str]:
    """`python train.py [-m] OVERRIDES…` with this interpreter: the command every end-to-end test runs."""
    return [sys.executable, str(PROJECT_DIR / "train.py"), *(["-m"] if multirun else []), *overrides]


def run_train(
    *overrides: str,
    env: dict[str, str] | None = None,
    cwd: os.PathLike | str | None = None,
    timeout: float = 600,
    multirun: bool = False,
) -> subprocess.CompletedProcess:
    """Runs `python train.py OVERRIDES…` to its end with its output captured (through the test worker's
    fork server: launcher.py); `env` is set on top of this process's environment."""
    return run_python(*train_command(*overrides, multirun=multirun)[1:], env={**os.environ, **(env or {})},
                      cwd=cwd, timeout=timeout)  # fmt: skip


def wait_for(
    condition: Callable[[], T],
    timeout: float,
    what: str,
    *,
    process: subprocess.Popen | None = None,
    every: float = 0.2,
) -> T:
    """Polls `condition` every `every` seconds until it returns something true, and returns that. At the
    deadline the test fails, naming `what`; with `process`, it fails as soon as that process has ended
    without the condition holding (with the end of its stderr, when it was piped). No wait goes on
    silently past its deadline."""
    deadline = time.monotonic() + timeout
    while True:
        ended = process is not None and process.poll() is not None
        value = condition()  # after the poll: what a process did before it ended still counts
        if value:
            return value
        if ended:
            stderr = process.stderr.read()[-3000:] if process.stderr and not process.stderr.closed else ""
            pytest.fail(f"the process ended (exit {process.returncode}) while waiting for {what}\n{stderr}")
        if time.monotonic() >= deadline:
            pytest.fail(f"timed out after {timeout} s waiting for {what}")
        time.sleep(every)


def child_processes(parent: subprocess.Popen, argument: str, recursive: bool = False) -> list[psutil.Process]:
    """The processes `parent` started (with `recursive`, theirs too) that have `argument` on their command
    line (`python -m MODULE …`: the module's name); none once `parent` has gone. One that ends while they
    are listed is left out."""
    try:
        children = psutil.Process(parent.pid).children(recursive=recursive)
    except psutil.NoSuchProcess:
        return []
    found = []
    for child in children:
        try:
            if argument in child.cmdline():
                found.append(child)
        except psutil.NoSuchProcess:  # it ended just then
            continue
    return found


def two_people(x=(30, 90), nose: tuple[bool, bool] = (True, True)) -> list[np.ndarray]:
    """Two upright people (pixel COCO-18, in a 128 × 96 frame) standing at `x`; a person without a nose has
    no face."""
    people = []
    for centre, has_nose in zip(x, nose, strict=True):
        pose = np.zeros((18, 3), np.float32)
        pose[:, 0] = centre + np.linspace(-8, 8, 18)
        pose[:, 1] = np.linspace(30, 90, 18)
        pose[:, 2] = 0.9
        pose[0] = (centre, 18, 0.9 if has_nose else 0.0)
        pose[1] = (centre, 32, 0.9)
        people.append(pose)
    return people


def closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@functools.cache
def _empty_store() -> Path:
    """An MLflow SQLite store with its tables and nothing else, made once per test process."""
    from mlflow import MlflowClient

    folder = Path(tempfile.mkdtemp(prefix="addressee-empty-store-"))
    atexit.register(shutil.rmtree, folder, True)
    MlflowClient(f"sqlite:///{folder}/mlflow.db").search_experiments()  # MLflow makes the tables here
    return folder / "mlflow.db"


def new_store(path: Path) -> str:
    """The URI of a new, empty MLflow SQLite store at `path`: a copy of one made once per test process.
    MLflow makes a new store's tables by running its ~50 schema migrations, about 3 s on the 2-core CPU
    in every process that opens a new file; the copy is the same database. The tests of what happens to
    a new store (tests/test_reliability.py, tests/test_quiet.py) let MLflow make theirs."""
    path.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(_empty_store(), path)
    return f"sqlite:///{path}"


class MlflowServer:
    """A real `mlflow server` on a local port, SQLite backend, that a test can stop and start again."""

    def __init__(self, root, backend: str | None = None):
        self.root, self.port = root, closed_port()
        self.backend = backend or new_store(root / "server.db")
        self.uri = f"http://127.0.0.1:{self.port}"
        self.process = None

    def start(self) -> None:
        import urllib.request

        command = [sys.executable, "-m", "mlflow", "server", "--backend-store-uri", self.backend,
                   "--artifacts-destination", str(self.root / "artifacts"), "--host", "127.0.0.1",
                   "--port", str(self.port), "--workers", "1"]  # fmt: skip
        env = {**os.environ, "MLFLOW_SERVER_ENABLE_JOB_EXECUTION": "false"}  # no job-runner processes (none needed)
        self.process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)

        def healthy() -> bool:
            try:
                urllib.request.urlopen(f"{self.uri}/health", timeout=2).read()
                return True
            except OSError:
                return False

        wait_for(healthy, 120, f"mlflow server {self.uri}/health", process=self.process)

    def stop(self) -> None:
        self.process.terminate()
        self.process.wait(timeout=60)
