"""The one answer to "is this run one job of a Hydra multirun (`-m`), and under which launcher?"."""

from __future__ import annotations


def multirun_launcher() -> str | None:
    """The Hydra launcher of the multirun this job is part of ("basic", "joblib", "submitit_slurm", …), or
    None outside a multirun (a single run, or no Hydra app at all: tests, notebooks)."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    if not (HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN):
        return None
    return str(HydraConfig.get().runtime.choices.get("hydra/launcher", "basic"))


def in_multirun() -> bool:
    """Whether this job is one of a Hydra multirun."""
    return multirun_launcher() is not None
