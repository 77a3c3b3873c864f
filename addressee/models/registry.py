"""Trained models in MLflow: the one a training run logged (`runs:/<run_id>`), registered versions
(`models:/<name>/<version>`, `@alias`, `models:/<model_id>`), and a local copy of either — the folder of
`config.yaml` + `weights.pt` that `load_network` loads. The model itself: `mlflow_model.py`."""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import mlflow
from mlflow import MlflowClient
from mlflow.entities import LoggedModel, Run
from mlflow.exceptions import MlflowException

from addressee.errors import AddresseeError, first_line
from addressee.files import atomic_dir
from addressee.paths import outputs_dir
from addressee.tracking import check_server, display_uri, resolve_uri

MODEL_NAME = "model"  # the name a training run logs its MLflow model under (checkpoint.log_model)
MODEL_FILES = ("config.yaml", "weights.pt")  # the model's own artifacts: all that loading it needs
T = TypeVar("T")


def model_folder(uri: str, tracking_uri: str | None = None) -> Path:
    """`runs:/<run_id>` (the model the run logged) or `models:/<name>/<version>` (also `models:/<name>@<alias>`
    and `models:/<model_id>`) → a local folder holding the model's `config.yaml` and `weights.pt`.

    `tracking_uri`: the store to ask (None: `resolve_uri()`, where `$MLFLOW_TRACKING_URI` wins); a server
    that does not answer is refused within seconds. Downloaded once into `<outputs>/models/<model_id>` (a
    logged model's id is unique across stores); a complete folder is reused, and a download lands under a
    temporary name first, so that an interrupted one is never taken for a model."""
    resolved = tracking_uri or resolve_uri()
    check_server(resolved)
    client = MlflowClient(resolved)
    model = guarded(uri, resolved, lambda: logged_model(client, uri))
    folder = outputs_dir() / "models" / model.model_id
    if all((folder / name).is_file() for name in MODEL_FILES):
        return folder
    from mlflow.artifacts import download_artifacts

    source = f"{model.artifact_location.rstrip('/')}/artifacts"  # the pyfunc model's own artifacts
    with atomic_dir(folder) as tmp:
        guarded(
            uri, resolved, lambda: download_artifacts(artifact_uri=source, dst_path=str(tmp), tracking_uri=resolved)
        )
        fetched = tmp / "artifacts"
        missing = [name for name in MODEL_FILES if not (fetched / name).is_file()]
        if missing:
            raise AddresseeError(uri, f"its MLflow model {model.model_id} holds no {', '.join(missing)}")
        for path in fetched.iterdir():
            path.rename(tmp / path.name)
        fetched.rmdir()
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
        registered = (
            client.get_model_version(name, version) if version else client.get_model_version_by_alias(name, alias)
        )
        # MLflow 3's SQL registry keeps a version's logged model only in its source, `models:/<model_id>`
        source = re.fullmatch(r"models:/(m-[0-9a-f]+)/?", registered.source or "")
        model_id = registered.model_id or (source.group(1) if source else None)
        if model_id is None:
            raise AddresseeError(uri, f"version {registered.version} of {name} was not registered from a logged model")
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
    found: list[LoggedModel] = []
    token: str | None = None
    while True:
        page = client.search_logged_models(
            experiment_ids=[exp_id], filter_string=f"name = '{name}' AND status = 'READY'", page_token=token
        )
        found.extend(page)
        token = page.token
        if not token:
            return found


def guarded(uri: str, tracking_uri: str, call: Callable[[], T]) -> T:
    """MLflow's errors as one sentence: the thing does not exist, or the store cannot be reached."""
    try:
        return call()
    except MlflowException as err:
        first = first_line(err) if str(err).strip() else str(err.error_code)
        if err.error_code in ("RESOURCE_DOES_NOT_EXIST", "NOT_FOUND", "INVALID_PARAMETER_VALUE"):
            raise AddresseeError(uri, f"no such run or model in {display_uri(tracking_uri)} ({first})") from None
        if "Max retries exceeded" in first or "timed out" in first.lower():  # MLflow's wording for no answer
            raise AddresseeError(uri, f"cannot reach the MLflow tracking server {display_uri(tracking_uri)}") from None
        raise AddresseeError(uri, f"MLflow at {display_uri(tracking_uri)} failed: {first[:300]}") from None
    except OSError:  # requests' connection errors are OSErrors too
        raise AddresseeError(uri, f"cannot reach the MLflow tracking server {display_uri(tracking_uri)}") from None


def register(name: str, run_id: str, tracking_uri: str | None = None) -> tuple[str, Run]:
    """Register the model that run `run_id` logged as a new version of `name`; returns
    `models:/<name>/<version>` and the run."""
    uri = tracking_uri or resolve_uri()
    check_server(uri)
    client = MlflowClient(uri)
    where = f"runs:/{run_id}"
    run = guarded(where, uri, lambda: client.get_run(run_id))
    model = guarded(where, uri, lambda: run_model(client, run))
    if model is None:
        raise AddresseeError(where, "the run logged no model: it was trained with checkpoint.log_model=false")
    return register_logged(name, run, model, uri, where), run


def register_logged(name: str, run: Run, model: LoggedModel, uri: str, where: str) -> str:
    """A new version of `name` from `model`, logged by `run`; returns `models:/<name>/<version>`. Sets
    MLflow's global tracking URI (the registry resolves the model's source there)."""
    client = MlflowClient(uri)
    # MLflow resolves a `models:/<model_id>` source on the global tracking URI, not on the client's
    mlflow.set_tracking_uri(uri)

    def create():
        try:
            client.create_registered_model(name)
        except MlflowException as err:
            if err.error_code != "RESOURCE_ALREADY_EXISTS":
                raise
        return client.create_model_version(
            name, f"models:/{model.model_id}", run_id=run.info.run_id, model_id=model.model_id
        )

    return f"models:/{name}/{guarded(where, uri, create).version}"
