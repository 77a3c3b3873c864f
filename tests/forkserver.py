"""The tests' fork server: a process that has imported what every `python train.py` and `python -m
addressee.…` imports (torch, Lightning, MLflow, Hydra, pandas, matplotlib: about 15 s on one core of the
2-core VM) and forks one child per command, so that a test's command starts in a fraction of a second.

It imports none of the project's code and touches no file, database or thread pool before forking: each
child imports the project itself, with its command's environment, working folder and arguments, exactly
as `python SCRIPT ARGS…` or `python -m MODULE ARGS…` would, and exits with the code Python would (the
atexit handlers run, non-daemon threads are joined). Tests that signal, time or watch a process start a
real one (docs/testing.md, "In parallel").

Protocol (launcher.py drives it): one JSON line a command on stdin, {"argv", "env", "cwd", "stdout",
"stderr"}; the answer is a line {"pid": N} once the child is forked, then {"status": CODE} when it ends.
"""

from __future__ import annotations

import json
import os
import signal
import sys

#: What the project's commands import before they do anything (never the project itself).
PRELOAD = (
    "numpy",
    "pandas",
    "torch",
    "lightning",
    "lightning.pytorch",
    "torchmetrics",
    "mlflow",
    "mlflow.tracking",
    "mlflow.entities",
    "mlflow.store.tracking.sqlalchemy_store",
    "sqlalchemy",
    "alembic",
    "hydra",
    "hydra._internal.utils",
    "omegaconf",
    "matplotlib",
    "matplotlib.pyplot",
    "captum.attr",
    "cv2",
    "psutil",
    "yaml",
)


def _run(argv: list[str]) -> int:
    """`python ARGV…` in this (forked) process: → the exit code Python would give."""
    import atexit
    import random
    import runpy
    import threading
    import traceback

    import numpy as np

    random.seed()  # a fresh interpreter's generators are seeded from the OS, not inherited
    np.random.seed()  # noqa: NPY002  # the legacy global generator is what needs a fresh seed
    try:
        if argv[0] == "-m":
            sys.argv = [argv[1], *argv[2:]]
            sys.path[0] = os.getcwd()
            runpy.run_module(argv[1], run_name="__main__", alter_sys=True)
        else:
            sys.argv = list(argv)
            sys.path[0] = os.path.dirname(os.path.abspath(argv[0]))
            runpy.run_path(argv[0], run_name="__main__")
        code = 0
    except SystemExit as done:
        if done.code is None:
            code = 0
        elif isinstance(done.code, int):
            code = done.code
        else:
            print(done.code, file=sys.stderr)
            code = 1
    except KeyboardInterrupt:
        traceback.print_exc()
        code = 128 + signal.SIGINT
    except BaseException:
        traceback.print_exc()
        code = 1
    threading._shutdown()  # type: ignore[attr-defined]  # what the interpreter does at exit, in its order
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    return code


def _child(request: dict, channel: tuple[int, int]) -> None:
    for fd in channel:
        os.close(fd)
    os.chdir(request["cwd"])
    os.environ.clear()
    os.environ.update(request["env"])
    null = os.open(os.devnull, os.O_RDONLY)
    out = os.open(request["stdout"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    err = os.open(request["stderr"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    for source, target in ((null, 0), (out, 1), (err, 2)):
        os.dup2(source, target)
        os.close(source)
    signal.signal(signal.SIGCHLD, signal.SIG_DFL)
    os._exit(_run(request["argv"]))


def main() -> None:
    # the protocol on duplicates of stdin and stdout; a stray print goes to stderr, never into the protocol
    requests, answers = os.dup(0), os.dup(1)
    os.dup2(os.open(os.devnull, os.O_RDONLY), 0)
    os.dup2(2, 1)
    for name in PRELOAD:
        __import__(name)
    with os.fdopen(requests, "r") as inbox, os.fdopen(answers, "w") as outbox:
        outbox.write(json.dumps({"ready": True}) + "\n")
        outbox.flush()
        for line in inbox:
            request = json.loads(line)
            sys.stdout.flush()
            sys.stderr.flush()
            pid = os.fork()
            if pid == 0:
                _child(request, (requests, answers))
            outbox.write(json.dumps({"pid": pid}) + "\n")
            outbox.flush()
            _, status = os.waitpid(pid, 0)
            outbox.write(json.dumps({"status": os.waitstatus_to_exitcode(status)}) + "\n")
            outbox.flush()


if __name__ == "__main__":
    main()
