"""MLflow tracking, the part every layer shares: the tracking URI, the store (created under a lock,
checked reachable), the client, the tags that mark runs, and the git commit a run was made from.

Built on it, each by its owner: a sweep's parent and child runs (`addressee.training.sweep_runs`), trained
models logged, registered and downloaded (`addressee.models.registry`), the run folder's record of its
MLflow run and `sync` (`addressee.training.journal`, `addressee.training.sync`). The command

    python -m addressee.tracking uri      # the URI every command here uses (`make ui` opens it)
    python -m addressee.tracking link     # the UI's runs table with the scores as columns (view.py)
    python -m addressee.tracking register --run RUN_ID --name NAME        # its model → models:/NAME/<v>
    python -m addressee.tracking register --sweep SWEEP --name NAME       # the sweep's best run's model
    python -m addressee.tracking sync RUN_FOLDER      # log a run the tracking server missed (idempotent)

is `addressee/tracking/__main__.py`.
"""

from __future__ import annotations

import os
import subprocess
import urllib.error
import urllib.request
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from mlflow import MlflowClient

from addressee.errors import AddresseeError, first_line
from addressee.files import locked
from addressee.paths import PROJECT_DIR, outputs_dir
from addressee.tracking import view

ROLE_TAG = "addressee.role"  # "sweep" on a parent, "run" on a child
SWEEP_TAG = "addressee.sweep"  # the sweep's name, on both
HASH_TAG = "addressee.config_hash"  # on a child: what "the same config" means for resuming
EXPECTED_TAG = "addressee.expected"  # on a parent: JSON list of the swept combinations
PARENT_TAG = "mlflow.parentRunId"  # MLflow's own nesting tag


#: Seconds an http(s) MLflow server has to answer its health check before a command refuses to go on.
SERVER_TIMEOUT_S = 5.0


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
        while (parent := cause.__cause__ or cause.__context__) is not None:
            cause = parent
        text = first_line(cause)
        raise AddresseeError(display_uri(uri), f"the MLflow store cannot be opened or written ({text})") from None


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
    database = Path(uri.removeprefix("sqlite:///")) if uri.startswith("sqlite:///") else None
    with locked(database.with_suffix(".lock") if database else None):
        client = MlflowClient(uri)  # a new SQLite store is created here, with its tables
        found = client.get_experiment_by_name(experiment)
        exp_id = found.experiment_id if found else client.create_experiment(experiment, artifact_location)
        if found is None or found.tags.get(KIND_TAG) is None:
            client.set_experiment_tag(exp_id, KIND_TAG, MODEL_TRAINING)
        if found is None:
            client.set_experiment_tag(exp_id, NOTE_TAG, "Addressee Estimation runs: one per fusion, head and fold.")
        if found is None or not view.is_current(found.tags.get(view.VIEW_TAG)):  # the UI's first page (view.py)
            client.set_experiment_tag(exp_id, view.VIEW_TAG, view.view_tag_value())
        return exp_id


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


def check_server(uri: str, advice: str = "start it, or point MLFLOW_TRACKING_URI elsewhere") -> None:
    """An http(s) MLflow server answers its health check within seconds, or the command stops here (MLflow's
    own client would retry for minutes). Other stores (SQLite, a folder) are local: nothing to check."""
    if not uri.startswith(("http://", "https://")):
        return
    try:
        with urllib.request.urlopen(f"{uri.rstrip('/')}/health", timeout=SERVER_TIMEOUT_S) as answer:
            answer.read()
    except urllib.error.HTTPError as err:
        if err.code in (401, 403):  # an authenticating proxy: reachable; MLflow's own client will log in
            return
        raise AddresseeError(uri, f"the MLflow tracking server answered HTTP {err.code} to its health check") from None
    except (TimeoutError, urllib.error.URLError, ConnectionError, OSError) as err:
        reason = getattr(err, "reason", err)
        raise AddresseeError(
            uri,
            f"the MLflow tracking server is not reachable ({reason}); {advice}",
        ) from None


#: How long an MLflow call waits for a server that went away before the run goes on off-line (unless set
#: in the environment): 3 retries 1, 2 and 4 s apart, 20 s per request — not MLflow's 7 retries over 255 s.
HTTP_RETRIES = {
    "MLFLOW_HTTP_REQUEST_MAX_RETRIES": "3",
    "MLFLOW_HTTP_REQUEST_BACKOFF_FACTOR": "1",
    "MLFLOW_HTTP_REQUEST_TIMEOUT": "20",
}


@contextmanager
def restored_environment(*names: str) -> Iterator[None]:
    """Environment variables `names` as they were before the block."""
    before = {name: os.environ.get(name) for name in names}
    try:
        yield
    finally:
        for name, value in before.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


@contextmanager
def bounded_retries() -> Iterator[None]:
    """Inside the block MLflow gives up on a server that went away after `HTTP_RETRIES` (unless the
    environment says otherwise); the process's environment, and the tracking URI that Lightning's logger
    sets, are restored after it."""
    with restored_environment("MLFLOW_TRACKING_URI", *HTTP_RETRIES):
        for name, value in HTTP_RETRIES.items():
            os.environ.setdefault(name, value)
        yield
