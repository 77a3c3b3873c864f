"""A sweep in MLflow: one parent run per sweep, found by the sweep's name (a rerun of the same sweep
reuses it) and created in the launching process before any job starts, so parallel jobs never race to
create it (nor the SQLite schema); one child run per configuration, carrying MLflow's own
`mlflow.parentRunId` tag (the UI nests it under the parent) and the hash of its resolved config, so that a
rerun can skip a job whose twin already FINISHED. What a sweep does with them: `sweeps.py`."""

from __future__ import annotations

import json

from mlflow import MlflowClient
from mlflow.entities import LoggedModel, Run

from addressee.errors import AddresseeError
from addressee.models.registry import guarded, logged_models, register_logged
from addressee.tracking import EXPECTED_TAG, HASH_TAG, PARENT_TAG, ROLE_TAG, SWEEP_TAG, check_server, resolve_uri

DEFAULT_METRIC = "test/sequence/f1_weighted"  # what `register --sweep` picks the best run by


def find_parent(client: MlflowClient, exp_id: str, sweep: str) -> Run | None:
    runs = client.search_runs(
        [exp_id],
        f"tags.`{ROLE_TAG}` = 'sweep' and tags.`{SWEEP_TAG}` = '{sweep}'",
        order_by=["attributes.start_time DESC"],
        max_results=1,
    )
    return runs[0] if runs else None


def create_parent(client: MlflowClient, exp_id: str, sweep: str, expected: list[dict] | None) -> str:
    tags = {ROLE_TAG: "sweep", SWEEP_TAG: sweep, **({EXPECTED_TAG: json.dumps(expected)} if expected else {})}
    return client.create_run(exp_id, run_name=f"sweep-{sweep}", tags=tags).info.run_id


def get_or_create_parent(client: MlflowClient, exp_id: str, sweep: str, expected: list[dict] | None) -> str:
    """The parent run of sweep `sweep` (created on first use; set RUNNING again on a rerun). `expected`
    combinations are added to those of earlier invocations (a sweep may be run in parts)."""
    parent = find_parent(client, exp_id, sweep)
    if parent is None:
        return create_parent(client, exp_id, sweep, expected)
    run_id = parent.info.run_id
    client.update_run(run_id, status="RUNNING")
    if expected is not None:
        earlier = json.loads(parent.data.tags.get(EXPECTED_TAG, "[]"))
        client.set_tag(run_id, EXPECTED_TAG, json.dumps(earlier + [c for c in expected if c not in earlier]))
    return run_id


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


def child_tags(parent_id: str, sweep: str, digest: str) -> dict[str, str]:
    """The tags that make a run a child of a sweep's parent."""
    return {PARENT_TAG: parent_id, SWEEP_TAG: sweep, ROLE_TAG: "run", HASH_TAG: digest}


def sweep_names(client: MlflowClient, exp_id: str) -> list[str]:
    """Every sweep with a parent run in the experiment."""
    runs = client.search_runs([exp_id], f"tags.`{ROLE_TAG}` = 'sweep'")
    return sorted({r.data.tags[SWEEP_TAG] for r in runs})  # create_parent tags a parent with both


def best_child(client: MlflowClient, experiment: str, sweep: str, metric: str) -> tuple[Run, LoggedModel]:
    """The FINISHED child of the sweep with the highest `metric` among those that logged a model."""
    found = client.get_experiment_by_name(experiment)
    parent = find_parent(client, found.experiment_id, sweep) if found else None
    if parent is None:
        raise AddresseeError(f"sweep {sweep}", f"no such sweep in experiment {experiment}")
    assert found is not None  # no parent without the experiment
    exp_id = found.experiment_id
    models = {m.source_run_id: m for m in sorted(logged_models(client, exp_id), key=lambda m: m.creation_timestamp)}
    done = [r for r in children(client, exp_id, parent.info.run_id) if r.info.status == "FINISHED"]
    candidates = [r for r in done if r.info.run_id in models and metric in r.data.metrics]
    if not candidates:
        raise AddresseeError(
            f"sweep {sweep}",
            f"none of its {len(done)} finished runs logged a model with {metric} "
            "(sweeps default to checkpoint.log_model=false; register a single run with --run)",
        )
    best = max(candidates, key=lambda r: r.data.metrics[metric])
    return best, models[best.info.run_id]


def register_best(
    name: str, sweep: str, metric: str = DEFAULT_METRIC, experiment: str = "addressee", tracking_uri: str | None = None
) -> tuple[str, Run]:
    """Register the model of the sweep's FINISHED child with the highest `metric` that logged one as a new
    version of `name`; returns `models:/<name>/<version>` and the run."""
    uri = tracking_uri or resolve_uri()
    check_server(uri)
    where = f"sweep {sweep}"
    run, model = guarded(where, uri, lambda: best_child(MlflowClient(uri), experiment, sweep, metric))
    return register_logged(name, run, model, uri, where), run
