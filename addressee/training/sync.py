"""`python -m addressee.tracking sync RUN_FOLDER`: a finished run folder logged to MLflow afterwards — what
a tracking server that went away during the run did not receive (docs/reliability.md)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from mlflow import MlflowClient
from mlflow.entities import Metric, Param, Run
from mlflow.exceptions import MlflowException

from addressee.errors import AddresseeError
from addressee.tracking import check_server, opening_store, prepare_store
from addressee.training.journal import JOURNAL, read_run_record, write_run_record

SYNCED_ARTIFACTS = ("config.yaml", "predictions.csv", "confusion.png")  # what a finished run logs, + explain/


def sync(folder: str | Path, tracking_uri: str | None = None) -> dict[str, int]:
    """Log a finished run folder to MLflow: whatever its run lacks of the folder's params, journaled
    metrics, explanation metrics and artifacts, then mark it FINISHED. Idempotent: a second call logs
    nothing. The run is the one its run.json names; where that store no longer has it, a new run is made
    (with the same tags, so a sweep's child stays its parent's) and run.json is updated."""
    folder = Path(folder)
    record = read_run_record(folder)
    if record is None:
        raise AddresseeError(
            folder, "has no run.json: it was not trained with the MLflow logger, or is not a run folder"
        )
    if not (folder / "predictions.csv").is_file():
        raise AddresseeError(
            folder, "holds no predictions.csv: the run did not finish testing, so there is nothing to sync"
        )
    uri = tracking_uri or os.environ.get("MLFLOW_TRACKING_URI") or record["tracking_uri"]
    check_server(uri)
    with opening_store(uri):
        client = MlflowClient(uri)
        run, record, new_run = _run_of(client, uri, folder, record)
        run_id = run.info.run_id
        params = [Param(k, v) for k, v in (record.get("params") or {}).items() if k not in run.data.params]
        for i in range(0, len(params), 100):
            client.log_batch(run_id, params=params[i : i + 100])
        counts = {"params": len(params), "metrics": _log_missing_metrics(client, run_id, folder)}
        counts |= {"artifacts": _log_missing_artifacts(client, run_id, folder), "new_run": int(new_run)}
        if client.get_run(run_id).info.status != "FINISHED":
            client.set_terminated(run_id, status="FINISHED")
    return {"run_id": run_id, **counts}


def _run_of(client: MlflowClient, uri: str, folder: Path, record: dict) -> tuple[Run, dict, bool]:
    """The run that run.json names, or a new one with its tags (run.json updated); whether it is new."""
    try:
        return client.get_run(record["run_id"]), record, False
    except MlflowException:
        pass
    exp_id = prepare_store(uri, "addressee")
    run = client.create_run(exp_id, tags=record.get("tags") or {})
    record = {**record, "run_id": run.info.run_id, "tracking_uri": uri, "experiment_id": exp_id}
    fields: dict[str, Any] = {k: record.get(k) for k in ("run_id", "tracking_uri", "experiment_id", "tags", "params")}
    write_run_record(folder, **fields)
    return run, record, True


def _log_missing_metrics(client: MlflowClient, run_id: str, folder: Path) -> int:
    """Log the journaled metric values the run does not have; how many. A value is the run's when it has
    the same key, step and value: its timestamp is not compared, since the journal and the logger each
    read the clock for one logging call (they can differ by a millisecond)."""
    have: dict[str, set] = {}
    missing = []
    for m in (Metric(k, float(v), ts, step) for k, v, ts, step in journaled_metrics(folder)):
        if m.key not in have:
            have[m.key] = {(h.step, h.value) for h in client.get_metric_history(run_id, m.key)}
        if (m.step, m.value) not in have[m.key]:
            missing.append(m)
            have[m.key].add((m.step, m.value))
    for i in range(0, len(missing), 1000):
        client.log_batch(run_id, metrics=missing[i : i + 1000])
    return len(missing)


def _log_missing_artifacts(client: MlflowClient, run_id: str, folder: Path) -> int:
    """Log the folder's results and explain/ files the run does not have; how many."""
    logged = {a.path for a in client.list_artifacts(run_id)}
    logged |= {a.path for a in client.list_artifacts(run_id, "explain")} if "explain" in logged else set()
    files: list[tuple[Path, str | None]] = [
        (folder / name, None) for name in SYNCED_ARTIFACTS if (folder / name).is_file() and name not in logged
    ]
    explain = folder / "explain"
    if explain.is_dir():
        fresh = [p for p in sorted(explain.iterdir()) if p.is_file() and f"explain/{p.name}" not in logged]
        files += [(path, "explain") for path in fresh]
    for path, under in files:
        client.log_artifact(run_id, str(path), artifact_path=under)
    return len(files)


def journaled_metrics(folder: Path) -> list[tuple[str, float, int, int]]:
    """(key, value, timestamp, step) of every metric the run journaled, and of its explanations' summary."""
    out = []
    journal = folder / JOURNAL
    if journal.is_file():
        for n, line in enumerate(journal.read_text().splitlines(), 1):
            try:
                entry = json.loads(line)
            except json.JSONDecodeError:
                raise AddresseeError(journal, f"line {n} is not valid JSON (a run cut while writing it?)") from None
            out += [(k, v, entry["timestamp"], entry["step"]) for k, v in entry["metrics"].items()]
    summary = folder / "explain" / "explain_summary.json"
    if summary.is_file():
        stamp = int(summary.stat().st_mtime * 1000)
        out += [(k, v, stamp, 0) for k, v in json.loads(summary.read_text())["metrics"].items()]
    return out
