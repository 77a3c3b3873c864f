"""The one exception type for bad input: its message names the file and the problem in one sentence."""

from __future__ import annotations

import difflib
import errno
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from functools import wraps
from pathlib import Path
from typing import ParamSpec, TypeVar

P = ParamSpec("P")
R = TypeVar("R")


class AddresseeError(ValueError):
    """Bad input (a corrupt store, a malformed corpus, an impossible split), not a bug."""

    def __init__(self, where: str | Path | None, problem: str):
        self.where = str(where) if where is not None else None
        self.problem = problem
        super().__init__(f"{where}: {problem}" if where is not None else problem)

    def __reduce__(self):  # survives pickling, so that a worker process's error reaches the parent whole
        return type(self), (self.where, self.problem)


def unknown_key(key: str, command: str, known: list[str]) -> AddresseeError:
    """A config key `command` does not have, with the known key (`known`: dotted keys, its siblings first)
    whose last part is nearest its own: `trainer.precison` → `trainer.precision`."""
    last: dict[str, str] = {}
    for full in known:
        last.setdefault(full.rpartition(".")[2], full)
    nearest = difflib.get_close_matches(key.rpartition(".")[2], list(last), n=1, cutoff=0.6)
    hint = f"; did you mean {last[nearest[0]]}?" if nearest else ""
    return AddresseeError(key, f"is not a key of {command}{hint}")


def exit_on_error(main: Callable[P, R]) -> Callable[P, R]:
    """Wrap a command-line entry point: bad input prints one line and exits 2; bugs keep their traceback."""

    @wraps(main)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        try:
            return main(*args, **kwargs)
        except AddresseeError as err:
            print(f"error: {err}", file=sys.stderr)
            sys.exit(2)

    return wrapper


def first_line(err: BaseException, limit: int = 300) -> str:
    """An exception's message cut to its first line (its type's name when it has none)."""
    return (str(err).strip().splitlines() or [type(err).__name__])[0][:limit]


#: OSError numbers that are the user's disk or permissions, not a bug → the sentence said for each.
_DISK_PROBLEMS = {
    errno.ENOSPC: "no space left on the device while writing",
    errno.EDQUOT: "disk quota exceeded while writing",
    errno.EACCES: "is not writable (permission denied)",
    errno.EPERM: "is not writable (operation not permitted)",
    errno.EROFS: "is on a read-only file system",
    errno.ENOTDIR: "cannot be made: part of its path is a file, not a folder",
}


@contextmanager
def writing(where: str | Path) -> Iterator[None]:
    """Turn a full disk or an unwritable folder inside the block into one AddresseeError naming `where`."""
    try:
        yield
    except OSError as err:
        if err.errno not in _DISK_PROBLEMS:
            raise
        raise AddresseeError(where, _DISK_PROBLEMS[err.errno]) from None
