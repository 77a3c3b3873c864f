"""The one exception type for bad input: its message names the file and the problem in one sentence."""

from __future__ import annotations

import sys
from collections.abc import Callable
from functools import wraps
from pathlib import Path


class AddresseeError(ValueError):
    """Bad input (a corrupt store, a malformed corpus, an impossible split), not a bug."""

    def __init__(self, where: str | Path | None, problem: str):
        self.where = str(where) if where is not None else None
        self.problem = problem
        super().__init__(f"{where}: {problem}" if where is not None else problem)


def exit_on_error(main: Callable[..., int | None]) -> Callable[..., int | None]:
    """Wrap a command-line entry point: bad input prints one line and exits 2; bugs keep their traceback."""

    @wraps(main)
    def wrapper(*args, **kwargs):
        try:
            return main(*args, **kwargs)
        except AddresseeError as err:
            print(f"error: {err}", file=sys.stderr)
            sys.exit(2)

    return wrapper
