"""Sweeps in MLflow: one parent run per sweep, one child run per (fusion, head, fold), and the
bookkeeping that lets a rerun resume (the parent/child runs themselves are `sweep_runs.py`'s).

- `SweepCallback` creates (or reopens) the sweep's parent run in the launching process before any job
  starts, and closes it when they end, counting the failures (and exiting non-zero if there were any).
- Each job joins the parent as a child (`sweep_membership`) with the hash of its resolved config: a
  rerun skips a job whose hash already FINISHED under the parent.
- A job that raises is marked FAILED and the sweep goes on.
"""

from __future__ import annotations

import hashlib
import json
import sys
import time
from itertools import product
from typing import Any, cast

from hydra.experimental.callback import Callback
from mlflow import MlflowClient
from omegaconf import DictConfig, OmegaConf

from addressee import tracking
from addressee.evaluation.keys import LEVELS, level_key
from addressee.training import sweep_runs
from addressee.training.build import is_mlflow
from addressee.training.trial import STORAGE_TAG, STUDY_TAG

#: Config keys that say where a run is written or logged, not what it computes (dotted: a nested key).
NOT_HASHED = ("output_dir", "logger", "sweep", "checkpoint.log_model", "evaluation")


def config_hash(cfg: DictConfig) -> str:
    """A short hash of everything that determines a run's result (the resolved config, minus where it goes)."""
    kept = OmegaConf.to_container(cfg, resolve=True)
    for key in NOT_HASHED:
        *parents, leaf = key.split(".")
        node = kept
        for parent in parents:
            node = node.get(parent) if isinstance(node, dict) else None
        if isinstance(node, dict):
            node.pop(leaf, None)
    return hashlib.sha256(json.dumps(kept, sort_keys=True, default=str).encode()).hexdigest()[:16]


def expand_sweep(params: dict[str, str] | None, command_line: list[str]) -> list[dict]:
    """The combinations a basic sweep launches: its `hydra.sweeper.params`, with the command line's
    overrides of the same keys (or extra sweeps, `fold=0,1`) taking precedence, as Hydra does."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parser = OverridesParser.create()
    specs = {key: f"{key}={value}" for key, value in (params or {}).items()}
    for text in command_line:
        override = parser.parse_override(text)
        if override.is_sweep_override() or override.get_key_element() in specs:
            specs[override.get_key_element()] = text
    axes = {}
    for key, text in specs.items():
        override = parser.parse_override(text)
        axes[key] = (
            [str(v) for v in override.sweep_string_iterator()]
            if override.is_sweep_override()
            else [str(override.value())]
        )
    return [dict(zip(axes, values, strict=True)) for values in product(*axes.values())]


def client_for(cfg: DictConfig) -> tuple[MlflowClient, str]:
    """The MLflow client and experiment id of the run's logger config."""
    log = cfg.logger
    return tracking.client_for(log.tracking_uri, log.experiment_name, log.artifact_location)


def is_named_mlflow_sweep(cfg: DictConfig) -> bool:
    """A named sweep logged to MLflow: the only kind with a parent run."""
    return bool(cfg.sweep.name) and is_mlflow(cfg)


def sweep_membership(cfg: DictConfig) -> tuple[dict[str, str], dict[str, float] | None]:
    """For a run of a named sweep: the tags that make it a child of the sweep's parent run, and — when a
    run with the same config already FINISHED there — that run's metrics (the job is then skipped)."""
    if not is_named_mlflow_sweep(cfg):
        return {}, None
    name = cfg.sweep.name
    client, exp_id = client_for(cfg)
    found = sweep_runs.find_parent(client, exp_id, name)  # made by SweepCallback in a multirun
    parent = found.info.run_id if found else sweep_runs.create_parent(client, exp_id, name, None)
    digest = config_hash(cfg)
    if cfg.sweep.skip_finished:
        twin = sweep_runs.finished_twin(client, exp_id, parent, digest)
        if twin is not None:
            return {}, {**twin.data.metrics, "skipped_run": twin.info.run_id}
    if sweep_runs.supersede_stale(client, exp_id, parent, digest):
        print(f"an earlier attempt of this config under sweep {name} never ended: marked KILLED")
    return sweep_runs.child_tags(parent, name, digest), None


class SweepCallback(Callback):
    """Creates (or reopens) the sweep's parent run before its jobs start, and closes it when they end."""

    def __init__(self) -> None:
        self.started = 0.0

    def on_multirun_start(self, config: DictConfig, **kwargs) -> None:
        if not is_named_mlflow_sweep(config):
            return
        self.started = time.time()
        client, exp_id = client_for(config)
        sweeper = config.hydra.sweeper
        params = (
            cast(dict[str, Any], OmegaConf.to_container(sweeper.params, resolve=False))
            if sweeper.get("params")
            else None
        )
        basic = "BasicSweeper" in str(sweeper.get("_target_", ""))
        task = list(config.hydra.overrides.task)
        expected = expand_sweep(params, task) if basic else None  # Optuna chooses its own trials
        run_id = sweep_runs.get_or_create_parent(client, exp_id, config.sweep.name, expected)
        if "OptunaSweeper" in str(sweeper.get("_target_", "")):  # the parent names its study (trial.py's tags)
            from addressee.training.study import location

            storage, study = location(config)
            client.set_tag(run_id, STUDY_TAG, study)
            client.set_tag(run_id, STORAGE_TAG, storage)
        print(f"sweep {config.sweep.name}: MLflow parent run {run_id} (experiment {config.logger.experiment_name})")

    def on_multirun_end(self, config: DictConfig, **kwargs) -> None:
        if not is_named_mlflow_sweep(config):
            return
        client, exp_id = client_for(config)
        parent = sweep_runs.find_parent(client, exp_id, config.sweep.name)
        assert parent is not None  # on_multirun_start created it
        runs = sweep_runs.children(client, exp_id, parent.info.run_id)
        now = [r for r in runs if r.info.start_time >= 1000 * self.started]
        failed = [r for r in now if r.info.status == "FAILED"]
        finished = {r.data.tags.get(tracking.HASH_TAG) for r in runs if r.info.status == "FINISHED"}
        client.set_tag(parent.info.run_id, "addressee.finished_runs", str(len(finished)))
        client.set_tag(parent.info.run_id, "addressee.failed_last_time", str(len(failed)))
        client.set_terminated(parent.info.run_id, status="FAILED" if failed else "FINISHED")
        print(
            f"sweep {config.sweep.name}: {len(now)} runs this time ({len(failed)} failed), "
            f"{len(finished)} distinct finished configs in all (parent {parent.info.run_id})"
        )
        for line in results_table(runs):
            print(line)
        if failed:
            names = ", ".join(r.info.run_name for r in failed)
            print(f"error: {len(failed)} runs of sweep {config.sweep.name} failed: {names}", file=sys.stderr)
            sys.exit(1)


def results_table(runs: list) -> list[str]:
    """The sweep's scores so far, as printed at its end: per model (fusion, head) the mean ± standard
    deviation (%, over its runs) of the weighted F1 at each level, and how many runs — every FINISHED
    child, the latest one per config, whether it ran this time or an earlier one (a resumed sweep prints
    the table of the whole sweep). Empty when nothing finished."""
    latest: dict[str, Any] = {}
    for run in sorted(runs, key=lambda r: r.info.start_time):
        if run.info.status == "FINISHED":
            latest[run.data.tags.get(tracking.HASH_TAG, run.info.run_id)] = run
    groups: dict[tuple[str, str], list] = {}
    for run in latest.values():
        groups.setdefault((run.data.tags.get("fusion", "?"), run.data.tags.get("head", "?")), []).append(run)
    if not groups:
        return []
    header = f"  {'model':<16} {'head':<12} {'runs':>4}  " + "  ".join(f"{LEVELS[lv]:>13}" for lv in LEVELS)
    lines = ["test weighted F1 (%), mean ± std over the finished runs:", header]
    for (model, head), group in sorted(groups.items()):
        cells = []
        for level in LEVELS:
            values = [100 * r.data.metrics[level_key(level)] for r in group if level_key(level) in r.data.metrics]
            if values:
                mean = sum(values) / len(values)
                std = (sum((v - mean) ** 2 for v in values) / len(values)) ** 0.5
                cells.append(f"{mean:6.2f} ± {std:5.2f}")
            else:
                cells.append(f"{'—':>13}")
        lines.append(f"  {model:<16} {head:<12} {len(group):>4}  " + "  ".join(cells))
    return lines
