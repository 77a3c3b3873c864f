"""Writing whole or not at all, in one place: every file and folder the project writes lands under a
temporary name beside its final one and is renamed into place when complete, so that an interrupt or a
full disk never leaves a half-written result that looks finished (and the disk's error is one line)."""

from __future__ import annotations

import hashlib
import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from addressee.errors import writing


def temporary_name(final: Path) -> Path:
    """The hidden name `final` is written under: `.<name>.tmp-<pid>` beside it."""
    return final.with_name(f".{final.name}.tmp-{os.getpid()}")


@contextmanager
def atomic_file(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path to write; renamed to `path` when the block ends without error, removed
    otherwise."""
    path = Path(path)
    tmp = temporary_name(path)
    try:
        with writing(path):
            yield tmp
            os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """`data` into `path` whole or not at all."""
    with atomic_file(path) as tmp:
        tmp.write_bytes(data)


def atomic_write_text(path: str | Path, text: str) -> None:
    """`text` into `path` whole or not at all."""
    atomic_write_bytes(path, text.encode())


@contextmanager
def locked(lock_path: Path | None) -> Iterator[None]:
    """The block runs holding an exclusive lock on the file `lock_path` (made when missing), one process at
    a time on that file; None: no lock (the block runs as it is)."""
    if lock_path is None:
        yield
        return
    import fcntl

    with open(lock_path, "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield  # the lock goes with the file's closing


@contextmanager
def atomic_dir(final: str | Path) -> Iterator[Path]:
    """Yield a new, empty temporary folder to fill; it replaces `final` (and whatever was there) when
    the block ends without error, and is removed otherwise."""
    final = Path(final)
    tmp = temporary_name(final)
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        with writing(final):
            tmp.mkdir(parents=True)
        yield tmp
        with writing(final):
            replace_dir(tmp, final)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def replace_dir(tmp: Path, final: Path) -> None:
    """Move a finished folder into place, replacing an older one."""
    if final.exists():
        old = final.with_name(f".{final.name}.old-{os.getpid()}")
        os.replace(final, old)
        os.replace(tmp, final)
        shutil.rmtree(old)
    else:
        os.replace(tmp, final)


def first_missing(folder: Path, files: dict[str, str]) -> Path | None:
    """The first of `files` (name → SHA-256) that is absent from `folder` or differs there, else None:
    how fetched public media are checked before a benchmark or test reads them."""
    for name, digest in files.items():
        path = folder / name
        if not path.is_file() or hashlib.sha256(path.read_bytes()).hexdigest() != digest:
            return path
    return None
