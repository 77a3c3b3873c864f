"""MLflow tracking, in one place: the tracking URI, the client, the experiment, a sweep's parent and child
runs, and the git commit a run was made from. Imported by training and by the report, importing neither.

    python -m addressee.tracking uri      # the URI every command here uses (`make ui` opens it)

Sweeps (one parent run per sweep, one child run per configuration):
- the parent is found by its sweep name — a rerun of the same sweep reuses it — and is created in the
  launching process before any job starts, so parallel jobs never race to create it (nor the SQLite schema);
- each child carries MLflow's own `mlflow.parentRunId` tag (the UI nests it under the parent) and the
  hash of its resolved config, so a rerun can skip a job whose twin already FINISHED.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from mlflow import MlflowClient
from mlflow.entities import Run

from addressee.paths import PROJECT_DIR, outputs_dir

ROLE_TAG = "addressee.role"  # "sweep" on a parent, "run" on a child
SWEEP_TAG = "addressee.sweep"  # the sweep's name, on both
HASH_TAG = "addressee.config_hash"  # on a child: what "the same config" means for resuming
EXPECTED_TAG = "addressee.expected"  # on a parent: JSON list of the swept combinations
PARENT_TAG = "mlflow.parentRunId"  # MLflow's own nesting tag


def default_uri() -> str:
    """The project's own store: a SQLite database under the outputs folder."""
    return f"sqlite:///{outputs_dir() / 'mlflow.db'}"


def resolve_uri(configured: str | None = None) -> str:
    """SPEC §10: `$MLFLOW_TRACKING_URI` when set, else `configured`, else `default_uri()`. The folder of
    a SQLite database is created, so that the first run can create the database."""
    uri = os.environ.get("MLFLOW_TRACKING_URI") or configured or default_uri()
    if uri.startswith("sqlite:///"):
        Path(uri.removeprefix("sqlite:///")).parent.mkdir(parents=True, exist_ok=True)
    return uri


def display_uri(uri: str) -> str:
    """The URI as a report prints it: a SQLite database inside the project as a relative path, so that a
    generated report does not carry the machine's folders."""
    if uri.startswith("sqlite:///"):
        path = Path(uri.removeprefix("sqlite:///")).resolve()
        if path.is_relative_to(PROJECT_DIR):
            return f"sqlite:///{path.relative_to(PROJECT_DIR)}"
    return uri


def experiment_id(client: MlflowClient, name: str, artifact_location: str | None = None) -> str:
    found = client.get_experiment_by_name(name)
    if found is not None:
        return found.experiment_id
    return client.create_experiment(name, artifact_location=artifact_location)


def client_for(uri: str | None, experiment: str, artifact_location: str | None = None) -> tuple[MlflowClient, str]:
    """A client on the resolved URI and the id of `experiment` (created on first use)."""
    client = MlflowClient(resolve_uri(uri))
    return client, experiment_id(client, experiment, artifact_location)


def git_commit() -> str:
    """The project's commit, `-dirty` when tracked files have changed; "unknown" outside a checkout."""
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=PROJECT_DIR, capture_output=True, text=True, check=True)
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=PROJECT_DIR,
            capture_output=True,
            text=True,
            check=True,
        )
        return sha.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


# ------------------------------------------------------------------------------- sweeps: parent and children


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
    return sorted({r.data.tags.get(SWEEP_TAG) for r in runs})


if __name__ == "__main__":
    if sys.argv[1:] != ["uri"]:
        sys.exit("usage: python -m addressee.tracking uri   (prints $MLFLOW_TRACKING_URI, or the project's default)")
    print(resolve_uri())
