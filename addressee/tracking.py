"""MLflow tracking, in one place: the tracking URI, the client, the experiment, a sweep's parent and child
runs, the git commit a run was made from, and trained models (logged, registered, downloaded). Imported
by training, serving and the report, importing none of them.

    python -m addressee.tracking uri      # the URI every command here uses (`make ui` opens it)
    python -m addressee.tracking register --run RUN_ID --name NAME        # its model → models:/NAME/<v>
    python -m addressee.tracking register --sweep SWEEP --name NAME       # the sweep's best run's model
    python -m addressee.tracking sync RUN_FOLDER      # log a run the tracking server missed (idempotent)

Sweeps (one parent run per sweep, one child run per configuration):
- the parent is found by its sweep name — a rerun of the same sweep reuses it — and is created in the
  launching process before any job starts, so parallel jobs never race to create it (nor the SQLite schema);
- each child carries MLflow's own `mlflow.parentRunId` tag (the UI nests it under the parent) and the
  hash of its resolved config, so a rerun can skip a job whose twin already FINISHED.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import mlflow
from mlflow import MlflowClient
from mlflow.entities import LoggedModel, Run
from mlflow.exceptions import MlflowException

from addressee.errors import AddresseeError, exit_on_error, first_line
from addressee.paths import PROJECT_DIR, outputs_dir

ROLE_TAG = "addressee.role"  # "sweep" on a parent, "run" on a child
SWEEP_TAG = "addressee.sweep"  # the sweep's name, on both
HASH_TAG = "addressee.config_hash"  # on a child: what "the same config" means for resuming
EXPECTED_TAG = "addressee.expected"  # on a parent: JSON list of the swept combinations
PARENT_TAG = "mlflow.parentRunId"  # MLflow's own nesting tag

MODEL_NAME = "model"  # the name a training run logs its MLflow model under (checkpoint.log_model)
MODEL_FILES = ("config.yaml", "weights.pt")  # the model's own artifacts: all that loading it needs
DEFAULT_METRIC = "test/sequence/f1_weighted"  # what `register --sweep` picks the best run by


def default_uri() -> str:
    """The project's own store: a SQLite database under the outputs folder."""
    return f"sqlite:///{outputs_dir() / 'mlflow.db'}"


def resolve_uri(configured: str | None = None) -> str:
    """method §10: `$MLFLOW_TRACKING_URI` when set, else `configured`, else `default_uri()`. The folder of
    a SQLite database is created, so that the first run can create the database."""
    uri = os.environ.get("MLFLOW_TRACKING_URI") or configured or default_uri()
    if uri.startswith("sqlite:///"):
        Path(uri.removeprefix("sqlite:///")).parent.mkdir(parents=True, exist_ok=True)
    return uri


@contextmanager
def opening_store(uri: str) -> Iterator[None]:
    """Turn a store that cannot be opened or written (a corrupt or read-only SQLite file, a server that
    refuses) into one line naming the URI and the root cause."""
    try:
        yield
    except AddresseeError:
        raise
    except Exception as err:  # SQLAlchemy, MLflow and Hydra's instantiate wrap one another
        cause: BaseException = err
        while cause.__cause__ is not None or cause.__context__ is not None:
            cause = cause.__cause__ or cause.__context__
        text = first_line(cause)
        raise AddresseeError(display_uri(uri), f"the MLflow store cannot be opened or written ({text})") from None


RUN_RECORD = "run.json"  # in a run folder: the MLflow run it was logged to


def write_run_record(
    folder: Path,
    run_id: str,
    tracking_uri: str,
    experiment_id: str,
    tags: dict | None = None,
    params: dict | None = None,
) -> None:
    """Note in a run folder which MLflow run holds it, with its tags and params: later commands log to it
    (explain), or log the whole folder again (`sync`)."""
    record = {"run_id": run_id, "tracking_uri": tracking_uri, "experiment_id": experiment_id,
              "tags": {k: str(v) for k, v in (tags or {}).items()},
              "params": {k: str(v)[:250] for k, v in (params or {}).items()}}  # fmt: skip
    tmp = folder / f".{RUN_RECORD}.tmp-{os.getpid()}"
    tmp.write_text(json.dumps(record, indent=2) + "\n")
    os.replace(tmp, folder / RUN_RECORD)


def read_run_record(folder: Path) -> dict | None:
    """The record `write_run_record` left in `folder`, or None (a run trained with logger=none)."""
    path = Path(folder) / RUN_RECORD
    if not path.is_file():
        return None
    try:
        record = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise AddresseeError(path, f"is not valid JSON ({err})") from None
    if not isinstance(record, dict) or not {"run_id", "tracking_uri"} <= set(record):
        raise AddresseeError(path, "is not a run record: it lacks run_id or tracking_uri")
    return record


def display_uri(uri: str) -> str:
    """The URI as a report prints it: a SQLite database inside the project as a relative path, so that a
    generated report does not carry the machine's folders."""
    if uri.startswith("sqlite:///"):
        path = Path(uri.removeprefix("sqlite:///")).resolve()
        if path.is_relative_to(PROJECT_DIR):
            return f"sqlite:///{path.relative_to(PROJECT_DIR)}"
    return uri


def client_for(uri: str | None, experiment: str, artifact_location: str | None = None) -> tuple[MlflowClient, str]:
    """A client on the resolved URI and the id of `experiment` (created on first use, see `prepare_store`)."""
    resolved = resolve_uri(uri)
    exp_id = prepare_store(resolved, experiment, artifact_location)
    return MlflowClient(resolved), exp_id


KIND_TAG = "mlflow.experimentKind"  # MLflow 3's UI opens an experiment in the view this names
MODEL_TRAINING = "custom_model_development"  # not "genai_development", whose first page asks for traces
NOTE_TAG = "mlflow.note.content"  # a run's (or experiment's) description in the UI


def prepare_store(uri: str, experiment: str, artifact_location: str | None = None) -> str:
    """The id of `experiment`, created with its store on first use, and marked as model training.

    For a SQLite store the first client is made under a file lock beside the database: two runs that
    start at once on a new store would otherwise both create its tables (one fails: "table ... already
    exists", or a migration that "expected to match one row") or both create the experiment."""
    lock = None
    if uri.startswith("sqlite:///"):
        import fcntl

        lock = open(Path(uri.removeprefix("sqlite:///")).with_suffix(".lock"), "a")  # noqa: SIM115
        fcntl.flock(lock, fcntl.LOCK_EX)
    try:
        client = MlflowClient(uri)  # a new SQLite store is created here, with its tables
        found = client.get_experiment_by_name(experiment)
        exp_id = found.experiment_id if found else client.create_experiment(experiment, artifact_location)
        if found is None or found.tags.get(KIND_TAG) is None:
            client.set_experiment_tag(exp_id, KIND_TAG, MODEL_TRAINING)
        if found is None:
            client.set_experiment_tag(exp_id, NOTE_TAG, "Addressee Estimation runs: one per fusion, head and fold.")
        return exp_id
    finally:
        if lock is not None:
            lock.close()  # releases the lock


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


# ----------------------------------------------------------------------------------------- trained models


def model_folder(uri: str, tracking_uri: str | None = None) -> Path:
    """`runs:/<run_id>` (the model the run logged) or `models:/<name>/<version>` (also `models:/<name>@<alias>`
    and `models:/<model_id>`) → a local folder holding the model's `config.yaml` and `weights.pt`.

    `tracking_uri`: the store to ask (None: `resolve_uri()`, where `$MLFLOW_TRACKING_URI` wins). Downloaded
    once into `<outputs>/models/<model_id>` (a logged model's id is unique across stores); a complete
    folder is reused, and a download lands under a temporary name first, so that an interrupted one is
    never taken for a model."""
    resolved = tracking_uri or resolve_uri()
    client = MlflowClient(resolved)
    model = _guard(uri, resolved, lambda: logged_model(client, uri))
    folder = outputs_dir() / "models" / model.model_id
    if all((folder / name).is_file() for name in MODEL_FILES):
        return folder
    folder.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=folder.parent, prefix=f".{model.model_id}-") as tmp:
        from mlflow.artifacts import download_artifacts

        source = f"{model.artifact_location.rstrip('/')}/artifacts"  # the pyfunc model's own artifacts
        _guard(uri, resolved, lambda: download_artifacts(artifact_uri=source, dst_path=tmp, tracking_uri=resolved))
        fetched = Path(tmp) / "artifacts"
        missing = [name for name in MODEL_FILES if not (fetched / name).is_file()]
        if missing:
            raise AddresseeError(uri, f"its MLflow model {model.model_id} holds no {', '.join(missing)}")
        shutil.rmtree(folder, ignore_errors=True)  # an incomplete folder left by hand
        try:
            fetched.rename(folder)
        except OSError:  # another process finished the same download first
            if not all((folder / name).is_file() for name in MODEL_FILES):
                raise
    return folder


def logged_model(client: MlflowClient, uri: str) -> LoggedModel:
    """The MLflow model (a LoggedModel) that `uri` names; AddresseeError when there is none."""
    runs = re.fullmatch(r"runs:/([^/]+)(?:/([^/]+))?/?", uri)
    models = re.fullmatch(r"models:/([^/@]+)(?:/([^/]+)|@([^/]+))?/?", uri)
    if runs:
        run = client.get_run(runs.group(1))
        found = run_model(client, run, runs.group(2) or MODEL_NAME)
        if found is None:
            raise AddresseeError(
                uri,
                "the run logged no model: it was trained with checkpoint.log_model=false (the default in a "
                "sweep); pass its run folder instead",
            )
        return found
    if models and (models.group(2) or models.group(3)):
        name, version, alias = models.groups()
        found = client.get_model_version(name, version) if version else client.get_model_version_by_alias(name, alias)
        # MLflow 3's SQL registry keeps a version's logged model only in its source, `models:/<model_id>`
        source = re.fullmatch(r"models:/(m-[0-9a-f]+)/?", found.source or "")
        model_id = found.model_id or (source.group(1) if source else None)
        if model_id is None:
            raise AddresseeError(uri, f"version {found.version} of {name} was not registered from a logged model")
        return client.get_logged_model(model_id)
    if models:
        return client.get_logged_model(models.group(1))
    raise AddresseeError(uri, "is not runs:/<run_id> or models:/<name>/<version>")


def run_model(client: MlflowClient, run: Run, name: str = MODEL_NAME) -> LoggedModel | None:
    """The last READY model named `name` that `run` logged, if any."""
    models = [m for m in logged_models(client, run.info.experiment_id, name) if m.source_run_id == run.info.run_id]
    return max(models, key=lambda m: m.creation_timestamp) if models else None


def logged_models(client: MlflowClient, exp_id: str, name: str = MODEL_NAME) -> list[LoggedModel]:
    """Every READY model named `name` in the experiment (all pages)."""
    found, token = [], None
    while True:
        page = client.search_logged_models(
            experiment_ids=[exp_id], filter_string=f"name = '{name}' AND status = 'READY'", page_token=token
        )
        found.extend(page)
        token = page.token
        if not token:
            return found


def _guard(uri: str, tracking_uri: str, call):
    """MLflow's errors as one sentence: the thing does not exist, or the store cannot be reached."""
    try:
        return call()
    except MlflowException as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else err.error_code
        if err.error_code in ("RESOURCE_DOES_NOT_EXIST", "NOT_FOUND", "INVALID_PARAMETER_VALUE"):
            raise AddresseeError(uri, f"no such run or model in {display_uri(tracking_uri)} ({first})") from None
        if "Max retries exceeded" in first or "timed out" in first.lower():  # MLflow's wording for no answer
            raise AddresseeError(uri, f"cannot reach the MLflow tracking server {display_uri(tracking_uri)}") from None
        raise AddresseeError(uri, f"MLflow at {display_uri(tracking_uri)} failed: {first[:300]}") from None
    except OSError:  # requests' connection errors are OSErrors too
        raise AddresseeError(uri, f"cannot reach the MLflow tracking server {display_uri(tracking_uri)}") from None


def register(
    name: str,
    run_id: str | None = None,
    sweep: str | None = None,
    metric: str = DEFAULT_METRIC,
    experiment: str = "addressee",
    tracking_uri: str | None = None,
) -> tuple[str, Run]:
    """Register the model of run `run_id` — or of the FINISHED child of `sweep` with the highest `metric`
    that logged one — as a new version of `name`; returns `models:/<name>/<version>` and the run. Sets
    MLflow's global tracking URI (the registry resolves the model's source there)."""
    uri = tracking_uri or resolve_uri()
    client = MlflowClient(uri)
    where = f"runs:/{run_id}" if run_id else f"sweep {sweep}"
    if run_id:
        run = _guard(where, uri, lambda: client.get_run(run_id))
        model = _guard(where, uri, lambda: run_model(client, run))
        if model is None:
            raise AddresseeError(where, "the run logged no model: it was trained with checkpoint.log_model=false")
    else:
        run, model = _guard(where, uri, lambda: best_child(client, experiment, sweep, metric))
    source = f"models:/{model.model_id}"
    # MLflow resolves a `models:/<model_id>` source on the global tracking URI, not on the client's
    mlflow.set_tracking_uri(uri)

    def create():
        try:
            client.create_registered_model(name)
        except MlflowException as err:
            if err.error_code != "RESOURCE_ALREADY_EXISTS":
                raise
        return client.create_model_version(name, source, run_id=run.info.run_id, model_id=model.model_id)

    version = _guard(where, uri, create)
    return f"models:/{name}/{version.version}", run


def best_child(client: MlflowClient, experiment: str, sweep: str, metric: str) -> tuple[Run, LoggedModel]:
    """The FINISHED child of the sweep with the highest `metric` among those that logged a model."""
    found = client.get_experiment_by_name(experiment)
    parent = find_parent(client, found.experiment_id, sweep) if found else None
    if parent is None:
        raise AddresseeError(f"sweep {sweep}", f"no such sweep in experiment {experiment}")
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


# ----------------------------------------------------------------------------------------------- sync

SYNCED_ARTIFACTS = ("config.yaml", "predictions.csv", "confusion.png")  # what a finished run logs, + explain/
JOURNAL = "metrics.jsonl"  # written by addressee.training.journal beside them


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
    counts = {"params": 0, "metrics": 0, "artifacts": 0, "new_run": 0}
    with opening_store(uri):
        client = MlflowClient(uri)
        try:
            run = client.get_run(record["run_id"])
        except MlflowException:
            run = None
        if run is None:
            exp_id = prepare_store(uri, "addressee")
            run = client.create_run(exp_id, tags=record.get("tags") or {})
            record = {**record, "run_id": run.info.run_id, "tracking_uri": uri, "experiment_id": exp_id}
            write_run_record(
                folder, **{k: record.get(k) for k in ("run_id", "tracking_uri", "experiment_id", "tags", "params")}
            )
            counts["new_run"] = 1
        run_id = run.info.run_id
        from mlflow.entities import Metric, Param

        params = [Param(k, v) for k, v in (record.get("params") or {}).items() if k not in run.data.params]
        for i in range(0, len(params), 100):
            client.log_batch(run_id, params=params[i : i + 100])
        counts["params"] = len(params)
        metrics = [Metric(k, float(v), ts, step) for k, v, ts, step in journaled_metrics(folder)]
        have: dict[str, set] = {}
        missing = []
        for m in metrics:
            if m.key not in have:
                have[m.key] = {(h.step, h.timestamp, h.value) for h in client.get_metric_history(run_id, m.key)}
            if (m.step, m.timestamp, m.value) not in have[m.key]:
                missing.append(m)
                have[m.key].add((m.step, m.timestamp, m.value))
        for i in range(0, len(missing), 1000):
            client.log_batch(run_id, metrics=missing[i : i + 1000])
        counts["metrics"] = len(missing)
        logged = {a.path for a in client.list_artifacts(run_id)}
        logged |= {a.path for a in client.list_artifacts(run_id, "explain")} if "explain" in logged else set()
        for name in SYNCED_ARTIFACTS:
            if (folder / name).is_file() and name not in logged:
                client.log_artifact(run_id, str(folder / name))
                counts["artifacts"] += 1
        explain = folder / "explain"
        if explain.is_dir():
            for path in sorted(explain.iterdir()):
                if path.is_file() and f"explain/{path.name}" not in logged:
                    client.log_artifact(run_id, str(path), artifact_path="explain")
                    counts["artifacts"] += 1
        if client.get_run(run_id).info.status != "FINISHED":
            client.set_terminated(run_id, status="FINISHED")
    return {"run_id": run_id, **counts}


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


# ------------------------------------------------------------------------------------------------ commands


@exit_on_error
def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m addressee.tracking",
        description="The MLflow tracking URI in effect, registering a training run's logged model, and logging a "
        "finished run folder that MLflow missed.",
        epilog="A registered version loads with StreamingEstimator.from_run('models:/NAME/VERSION').",
    )
    commands = parser.add_subparsers(dest="command", required=True)
    commands.add_parser("uri", help="print $MLFLOW_TRACKING_URI, or the project's default")
    reg = commands.add_parser("register", help="register a run's logged model as a new version of a model")
    which = reg.add_mutually_exclusive_group(required=True)
    which.add_argument("--run", metavar="RUN_ID", help="the training run whose model to register")
    which.add_argument("--sweep", metavar="SWEEP_NAME", help="register the model of the sweep's best run")
    reg.add_argument("--metric", default=DEFAULT_METRIC, help=f"--sweep: higher is better (default {DEFAULT_METRIC})")
    reg.add_argument("--name", required=True, metavar="MODEL_NAME", help="the registered model (created on first use)")
    reg.add_argument("--experiment", default="addressee", help="--sweep: the experiment (default addressee)")
    syn = commands.add_parser("sync", help="log a finished run folder to MLflow (after the server failed mid-run)")
    syn.add_argument("folder", metavar="RUN_FOLDER", help="the run folder (config.yaml, run.json, predictions.csv)")
    syn.add_argument(
        "--tracking-uri", default=None, help="where to log ($MLFLOW_TRACKING_URI wins; default: run.json's)"
    )
    args = parser.parse_args(argv)
    if args.command == "uri":
        print(resolve_uri())
        return
    if args.command == "sync":
        done = sync(args.folder, args.tracking_uri)
        what = ", ".join(f"{done[k]} {k}" for k in ("params", "metrics", "artifacts"))
        made = " (a new run: the store no longer had the old one)" if done["new_run"] else ""
        nothing = " — nothing was missing" if not any(done[k] for k in ("params", "metrics", "artifacts")) else ""
        print(f"synced {args.folder} → MLflow run {done['run_id']}{made}: logged {what}{nothing}")
        return
    uri, run = register(args.name, args.run, args.sweep, args.metric, args.experiment)
    value = run.data.metrics.get(args.metric)
    score = f"{args.metric} {value:.4f}" if value is not None else f"no {args.metric}"
    print(f"registered {uri} (run {run.info.run_id}, {score})")


if __name__ == "__main__":
    main()
