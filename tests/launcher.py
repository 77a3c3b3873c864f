"""`run_python(ARGS…)`: `python ARGS…` to its end, its output captured, as `subprocess.run` gives it, but
forked from the test worker's fork server (forkserver.py), which has already imported torch, Lightning
and MLflow: a command starts in well under a second instead of about 15 s on one core. The child runs
the same code with the command's environment, folder and arguments; only the interpreter's start is
shared. `ADDRESSEE_TESTS_FRESH_PROCESSES=1` runs every command in a new interpreter instead."""

from __future__ import annotations

import atexit
import json
import os
import select
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

FRESH = os.environ.get("ADDRESSEE_TESTS_FRESH_PROCESSES") == "1"


class ForkServer:
    """One fork server per test worker, started on first use, one command at a time."""

    def __init__(self) -> None:
        self.process: subprocess.Popen | None = None
        self.buffer = b""
        self.lock = threading.Lock()

    def _start(self) -> subprocess.Popen:
        if self.process is None or self.process.poll() is not None:
            self.process = subprocess.Popen(
                [sys.executable, str(Path(__file__).with_name("forkserver.py"))],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                bufsize=0,
            )
            self.buffer = b""
            if json.loads(self._read(300, "the fork server to import torch, Lightning and MLflow")) != {"ready": True}:
                raise RuntimeError("the tests' fork server did not start")
        return self.process

    def _read(self, timeout: float, what: str) -> str:
        """The server's next line; its stdout is read unbuffered, so that select() sees every line."""
        assert self.process is not None and self.process.stdout is not None
        fd = self.process.stdout.fileno()
        deadline = time.monotonic() + timeout
        while b"\n" not in self.buffer:
            ready, _, _ = select.select([fd], [], [], max(deadline - time.monotonic(), 0))
            if not ready:
                raise TimeoutError(f"timed out after {timeout:.0f} s waiting for {what}")
            chunk = os.read(fd, 65536)
            if not chunk:
                ended = self.process.wait()
                raise RuntimeError(f"the tests' fork server ended (exit {ended}) while waiting for {what}")
            self.buffer += chunk
        line, _, self.buffer = self.buffer.partition(b"\n")
        return line.decode()

    def run(self, argv: list[str], env: dict[str, str], cwd: str, timeout: float) -> subprocess.CompletedProcess:
        with self.lock, tempfile.TemporaryDirectory() as tmp:
            server = self._start()
            out, err = Path(tmp, "stdout"), Path(tmp, "stderr")
            request = {"argv": argv, "env": env, "cwd": cwd, "stdout": str(out), "stderr": str(err)}
            assert server.stdin is not None
            server.stdin.write((json.dumps(request) + "\n").encode())
            server.stdin.flush()
            pid = json.loads(self._read(60, "the fork server's child"))["pid"]
            deadline = time.monotonic() + timeout
            try:
                status = json.loads(self._read(deadline - time.monotonic(), " ".join(argv)))["status"]
            except TimeoutError:
                os.kill(pid, signal.SIGKILL)
                self._read(60, "the killed child's status")
                raise subprocess.TimeoutExpired(argv, timeout, out.read_text(), err.read_text()) from None
            return subprocess.CompletedProcess(
                [sys.executable, *argv], status, out.read_text(errors="replace"), err.read_text(errors="replace")
            )

    def close(self) -> None:
        if self.process is not None and self.process.poll() is None:
            assert self.process.stdin is not None
            self.process.stdin.close()
            self.process.wait(timeout=30)


_SERVER = ForkServer()
atexit.register(_SERVER.close)


def run_python(
    *args: str,
    env: dict[str, str] | None = None,
    cwd: os.PathLike | str | None = None,
    timeout: float = 600,
    check: bool = False,
) -> subprocess.CompletedProcess:
    """`python ARGS…` (a script and its arguments, or `-m MODULE …`) to its end, output captured as text;
    `env` is the whole environment (default: this process's); `check` raises on a non-zero exit, as
    `subprocess.run` does."""
    env = dict(os.environ if env is None else env)
    if FRESH:
        command = [sys.executable, *args]
        return subprocess.run(command, capture_output=True, text=True, env=env, cwd=cwd, timeout=timeout, check=check)
    done = _SERVER.run(list(args), env, str(cwd or os.getcwd()), timeout)
    if check:
        done.check_returncode()
    return done
