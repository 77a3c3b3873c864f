"""Fixtures every test file may use: the tiny synthetic corpus and the overrides that point at it. The
importable helpers (the short-run overrides, `python train.py`, `wait_for`) are in helpers.py; the two
tiers (`make test`, `make test-fast`) and the `slow` marker are described in docs/testing.md."""

from __future__ import annotations

from pathlib import Path

import pytest

from addressee.data.synthetic import SyntheticConfig, synthetic_store

#: A tiny synthetic corpus: 3 slots, ~15 % of the paper's size per slot (a second to generate).
TINY = SyntheticConfig(seed=0, scale=0.15, n_slots=3)


@pytest.fixture(scope="session")
def tiny_store(tmp_path_factory) -> Path:
    return synthetic_store(TINY, cache=tmp_path_factory.mktemp("cache"), quiet=True)


@pytest.fixture(scope="session")
def tiny_data_overrides(tiny_store) -> list[str]:
    """Hydra overrides that point the data group at the tiny store."""
    return ["data=store", f"data.path={tiny_store}", "data.val_per_class=3"]
