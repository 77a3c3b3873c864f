"""Fixtures every test file may use: the tiny synthetic corpus and the overrides that point at it. The
importable helpers (the short-run overrides, `python train.py`, `wait_for`) are in helpers.py; the two
tiers (`make test`, `make test-fast`) and the `slow` marker are described in docs/testing.md."""

from __future__ import annotations

import copy
import functools
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

#: pytest-xdist runs the suite in worker processes, one per core (pyproject.toml). Each worker, and every
#: process it starts, gets one CPU thread: two workers' thread pools on the same two cores slow each other
#: many times over (docs/testing.md, "In parallel"). Set before torch is imported.
ONE_THREAD = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
if os.environ.get("PYTEST_XDIST_WORKER"):
    os.environ.update(ONE_THREAD)
    import torch

    torch.set_num_threads(1)

import pytest  # noqa: E402

if TYPE_CHECKING:
    from omegaconf import DictConfig

# Nothing here imports torch or the project at import time but in a worker: pytest-xdist's controller, which
# runs no test, loads this file too, and those imports (about 5 s of CPU) would slow the workers it starts.


@pytest.hookimpl(wrapper=True)
def pytest_collection(session):
    """pytest imports each test file with its asserts rewritten and keeps the rewritten bytecode in the tests'
    __pycache__ (git-ignored), but writes none where Python is told to write none (PYTHONDONTWRITEBYTECODE, as
    on CI machines): then each worker rewrites every test file on every run, about 2 s of its start. While
    the files are collected their bytecode is written either way; the tests run with the environment's
    setting."""
    dont_write, sys.dont_write_bytecode = sys.dont_write_bytecode, False
    try:
        return (yield)
    finally:
        sys.dont_write_bytecode = dont_write


@pytest.hookimpl(wrapper=True)
def pytest_cmdline_main(config):
    """A pytest-xdist worker leaves without the interpreter's teardown once its session is over. By then it
    has sent every result to the controller and run every fixture's teardown and pytest's own cleanup; what
    is left is freeing the modules it imported (torch, Lightning, MLflow), some seconds the controller waits
    for before it reports. The worker's fork server (launcher.py), if it started one, reads the end of its
    input then and exits on its own, as it does when a worker is killed."""
    code = yield
    if os.environ.get("PYTEST_XDIST_WORKER"):
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(int(code))
    return code


def composed_once(compose: Callable[..., DictConfig]) -> Callable[..., DictConfig]:
    """`addressee.config._hydra_compose` for the tests: each config composed once per worker and handed out as
    a deep copy (≈ 4 ms, against ≈ 150 ms to compose; the fast tier's two workers composed 251 times, 72 of
    them a config the same worker had composed before). conf/ does not change while the tests run, the
    interpolations that read the environment or the clock are resolved when read, not when composed, and a
    composition that fails is not kept, so each refusal is Hydra's own, every time. A config with Hydra's
    own node (`with_hydra`, which holds the working folder) is composed every time."""

    composed: dict[tuple, DictConfig] = {}

    @functools.wraps(compose)
    def once(config_name: str, overrides: list[str], with_hydra: bool = False) -> DictConfig:
        if with_hydra:
            return compose(config_name, overrides, with_hydra)
        key = (config_name, tuple(overrides))
        if key not in composed:
            composed[key] = compose(config_name, overrides)
        return copy.deepcopy(composed[key])

    return once


def pytest_configure(config):
    import addressee.config  # omegaconf, no torch: about 0.1 s

    addressee.config._hydra_compose = composed_once(addressee.config._hydra_compose)


def tiny_config():
    """A tiny synthetic corpus: 3 slots, ~15 % of the paper's size per slot (a second to generate)."""
    from addressee.data.synthetic import SyntheticConfig

    return SyntheticConfig(seed=0, scale=0.15, n_slots=3)


def __getattr__(name: str):
    if name == "TINY":  # `from tests.conftest import TINY`, made when a test file asks for it
        return tiny_config()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@pytest.fixture(scope="session")
def tiny_store(tmp_path_factory) -> Path:
    from addressee.data.synthetic import synthetic_store

    return synthetic_store(tiny_config(), cache=tmp_path_factory.mktemp("cache"), quiet=True)


@pytest.fixture(scope="session")
def tiny_data_overrides(tiny_store) -> list[str]:
    """Hydra overrides that point the data group at the tiny store."""
    return ["data=store", f"data.path={tiny_store}", "data.val_per_class=3"]


#: The files whose tests take longest all together (their times from `--durations=0`, docs/testing.md):
#: they go to the workers first, and the many short files fill in after them, so that no worker is left
#: running a long file alone at the end (longest first; pytest-xdist's own order, by the number of tests
#: in a file, sent the 3-test explanation checks near the end). Only the order depends on this list.
LONGEST_FIRST = (
    "test_explain_sanity.py",
    "test_sweep_launchers.py",
    "test_reliability.py",
    "test_preprocess.py",
    "test_optuna.py",
    "test_serving.py",
    "test_export.py",
)


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    # a stable sort: the tests of a file, and the files not listed, stay in the order they were collected
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))
