"""Sweeps in MLflow (issue 5): one parent run per sweep, one child run per (fusion, head, fold), and the
bookkeeping that lets a rerun resume.

- The parent is found by its sweep name (`sweep.name`) — a rerun of the same sweep reuses it — and is
  created by `SweepCallback` in the launching process before any job starts, so parallel jobs never
  race to create it (nor to create the SQLite schema).
- Each child carries MLflow's own `mlflow.parentRunId` tag (the UI nests it under the parent) and the
  hash of its resolved config: a rerun skips a job whose hash already FINISHED under the parent.
- A job that raises is marked FAILED and the sweep goes on; `SweepCallback` counts the failures when the
  sweep ends and exits non-zero if there were any.
"""

from __future__ import annotations

import hashlib
import json
import sys
import time
from itertools import product

from hydra.experimental.callback import Callback
from mlflow import MlflowClient
from mlflow.entities import Run
from omegaconf import DictConfig, OmegaConf

ROLE_TAG = "addressee.role"  # "sweep" on a parent, "run" on a child
SWEEP_TAG = "addressee.sweep"  # the sweep's name, on both
HASH_TAG = "addressee.config_hash"  # on a child: what "the same config" means for resuming
EXPECTED_TAG = "addressee.expected"  # on a parent: JSON list of the swept combinations
PARENT_TAG = "mlflow.parentRunId"  # MLflow's own nesting tag

#: Config keys that say where a run is written or logged, not what it computes.
NOT_HASHED = ("output_dir", "logger", "sweep")


def config_hash(cfg: DictConfig) -> str:
    """A short hash of everything that determines a run's result (the resolved config, minus where it goes)."""
    resolved = OmegaConf.to_container(cfg, resolve=True)
    kept = {k: v for k, v in resolved.items() if k not in NOT_HASHED}
    return hashlib.sha256(json.dumps(kept, sort_keys=True, default=str).encode()).hexdigest()[:16]


def experiment_id(client: MlflowClient, name: str, artifact_location: str | None) -> str:
    found = client.get_experiment_by_name(name)
    if found is not None:
        return found.experiment_id
    return client.create_experiment(name, artifact_location=artifact_location)


def find_parent(client: MlflowClient, exp_id: str, sweep: str) -> Run | None:
    runs = client.search_runs(
        [exp_id],
        f"tags.`{ROLE_TAG}` = 'sweep' and tags.`{SWEEP_TAG}` = '{sweep}'",
        order_by=["attributes.start_time DESC"],
        max_results=1,
    )
    return runs[0] if runs else None


def get_or_create_parent(client: MlflowClient, exp_id: str, sweep: str, expected: list[dict] | None) -> str:
    """The parent run of sweep `sweep` (created on first use; set RUNNING again on a rerun). `expected`
    combinations are added to those of earlier invocations (a sweep may be run in parts)."""
    parent = find_parent(client, exp_id, sweep)
    if parent is not None and expected is not None:
        earlier = json.loads(parent.data.tags.get(EXPECTED_TAG, "[]"))
        expected = earlier + [combo for combo in expected if combo not in earlier]
    if parent is None:
        return create_parent(client, exp_id, sweep, expected)
    tags = {EXPECTED_TAG: json.dumps(expected)} if expected is not None else {}
    run_id = parent.info.run_id
    client.update_run(run_id, status="RUNNING")
    for key, value in tags.items():
        client.set_tag(run_id, key, value)
    return run_id


def create_parent(client: MlflowClient, exp_id: str, sweep: str, expected: list[dict] | None) -> str:
    tags = {ROLE_TAG: "sweep", SWEEP_TAG: sweep, **({EXPECTED_TAG: json.dumps(expected)} if expected else {})}
    return client.create_run(exp_id, run_name=f"sweep-{sweep}", tags=tags).info.run_id


def children(client: MlflowClient, exp_id: str, parent_id: str) -> list[Run]:
    return client.search_runs(
        [exp_id], f"tags.`{PARENT_TAG}` = '{parent_id}'", order_by=["attributes.start_time ASC"], max_results=50000
    )


def twins(client: MlflowClient, exp_id: str, parent_id: str, digest: str, status: str) -> list[Run]:
    """The parent's children with this config hash and run status."""
    return client.search_runs(
        [exp_id],
        f"tags.`{PARENT_TAG}` = '{parent_id}' and tags.`{HASH_TAG}` = '{digest}' and attributes.status = '{status}'",
    )


def finished_twin(client: MlflowClient, exp_id: str, parent_id: str, digest: str) -> Run | None:
    """A FINISHED child of the parent with the same config hash, if any (the job need not run again)."""
    runs = twins(client, exp_id, parent_id, digest, "FINISHED")
    return runs[0] if runs else None


def supersede_stale(client: MlflowClient, exp_id: str, parent_id: str, digest: str) -> int:
    """Mark RUNNING children with this hash (a killed earlier attempt) as KILLED; returns how many."""
    stale = twins(client, exp_id, parent_id, digest, "RUNNING")
    for run in stale:
        client.set_terminated(run.info.run_id, status="KILLED")
    return len(stale)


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
    from addressee.experiment import tracking_uri

    client = MlflowClient(tracking_uri(cfg))
    return client, experiment_id(client, cfg.logger.experiment, cfg.logger.get("artifact_location"))


class SweepCallback(Callback):
    """Creates (or reopens) the sweep's parent run before its jobs start, and closes it when they end."""

    def __init__(self) -> None:
        self.started = 0.0

    def on_multirun_start(self, config: DictConfig, **kwargs) -> None:
        if not config.get("sweep", {}).get("name") or config.logger.kind != "mlflow":
            return
        self.started = time.time()
        client, exp_id = client_for(config)
        sweeper = config.hydra.sweeper
        params = OmegaConf.to_container(sweeper.params, resolve=False) if sweeper.get("params") else None
        basic = "BasicSweeper" in str(sweeper.get("_target_", ""))
        task = list(config.hydra.overrides.task)
        expected = expand_sweep(params, task) if basic else None  # Optuna chooses its own trials
        run_id = get_or_create_parent(client, exp_id, config.sweep.name, expected)
        print(f"sweep {config.sweep.name}: MLflow parent run {run_id} (experiment {config.logger.experiment})")

    def on_multirun_end(self, config: DictConfig, **kwargs) -> None:
        if not config.get("sweep", {}).get("name") or config.logger.kind != "mlflow":
            return
        client, exp_id = client_for(config)
        parent = find_parent(client, exp_id, config.sweep.name)
        runs = children(client, exp_id, parent.info.run_id)
        now = [r for r in runs if r.info.start_time >= 1000 * self.started]
        failed = [r for r in now if r.info.status == "FAILED"]
        finished = {r.data.tags.get(HASH_TAG) for r in runs if r.info.status == "FINISHED"}
        client.set_tag(parent.info.run_id, "addressee.finished_runs", str(len(finished)))
        client.set_tag(parent.info.run_id, "addressee.failed_last_time", str(len(failed)))
        client.set_terminated(parent.info.run_id, status="FAILED" if failed else "FINISHED")
        print(
            f"sweep {config.sweep.name}: {len(now)} runs this time ({len(failed)} failed), "
            f"{len(finished)} distinct finished configs in all (parent {parent.info.run_id})"
        )
        if failed:
            names = ", ".join(r.info.run_name for r in failed)
            print(f"error: {len(failed)} runs of sweep {config.sweep.name} failed: {names}", file=sys.stderr)
            sys.exit(1)
