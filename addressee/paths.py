"""The one place that resolves project paths (config, outputs, corpus cache)."""

from __future__ import annotations

import os
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
PROJECT_DIR = PACKAGE_DIR.parent
CONF_DIR = PROJECT_DIR / "conf"


def group_options(group: str) -> tuple[str, ...]:
    """The options of a config group, as its files under conf/<group>/ name them (the one list there is)."""
    return tuple(sorted(path.stem for path in (CONF_DIR / group).glob("*.yaml")))


def outputs_dir() -> Path:
    """`$ADDRESSEE_OUTPUTS` or `<project>/outputs`: run outputs, the MLflow database, the corpus cache."""
    return Path(os.environ.get("ADDRESSEE_OUTPUTS", PROJECT_DIR / "outputs")).resolve()


def cache_dir() -> Path:
    """Where generated corpora are cached (`$ADDRESSEE_CACHE` or `outputs/cache`)."""
    return Path(os.environ.get("ADDRESSEE_CACHE", outputs_dir() / "cache")).resolve()
