"""What the benchmarks on fetched public media share: checking the files against their SHA-256."""

from __future__ import annotations

import hashlib
from pathlib import Path


def first_missing(folder: Path, files: dict[str, str]) -> Path | None:
    """The first of `files` (name → SHA-256) that is absent from `folder` or differs there, else None."""
    for name, digest in files.items():
        path = folder / name
        if not path.is_file() or hashlib.sha256(path.read_bytes()).hexdigest() != digest:
            return path
    return None
