"""The MLflow UI's first page: the experiment's runs table with the scores as columns, without a click.

MLflow 3's UI keeps a runs table's columns in the browser (localStorage), not in the address, and opens an
experiment in its GenAI view unless the address says `workflowType=machine_learning`. What it does read
from the server is a *shared view*: an experiment tag `mlflow.sharedViewState.<key>` holding the table's
state (columns, their order and widths, the sort), applied when the address carries
`viewStateShareKey=<key>`. `prepare_store` tags every experiment of the project with the view below, and
`ui_link` is the address that opens it (`make ui` and every training run print it)."""

from __future__ import annotations

import json
import time
from urllib.parse import quote

VIEW_KEY = "scores"
VIEW_TAG = f"mlflow.sharedViewState.{VIEW_KEY}"
VIEW_NAME = "Scores: weighted F1 per level"
#: The three levels' weighted F1 (method §8; addressee.evaluation.keys.level_key, a test holds them equal).
SCORE_METRICS = ("test/sequence/f1_weighted", "test/utterance/f1_weighted", "test/first/f1_weighted")
#: What tells runs apart: the model, its fusion (a 2023 strategy, or the composed model's name), head, fold.
RUN_PARAMS = ("fusion", "head", "model", "fold")
UI_ADDRESS = "http://127.0.0.1:5000"  # `make ui`


def column(kind: str, name: str) -> str:
    """A runs-table column's id as the UI writes it: metrics.`test/sequence/f1_weighted`."""
    return f"{kind}.`{name}`"


def table_state() -> dict:
    metrics = [column("metrics", m) for m in SCORE_METRICS]
    params = [column("params", p) for p in RUN_PARAMS]
    return {
        "selectedColumns": metrics + params,
        "columnOrder": [column("attributes", "Run Name"), *metrics, *params],
        "columnWidths": {m: 210 for m in metrics},  # the whole metric name in the header
        "orderByKey": metrics[0],
        "orderByAsc": False,
    }


def view_tag_value(now_ms: int | None = None) -> str:
    """The tag's value: the UI's shared-view envelope (a name, times, the state as a JSON string)."""
    now = int(time.time() * 1000) if now_ms is None else now_ms
    return json.dumps({"name": VIEW_NAME, "createdAt": now, "updatedAt": now, "state": json.dumps(table_state())})


def is_current(value: str | None) -> bool:
    """Whether an experiment's view tag already holds this version's table state."""
    try:
        return value is not None and json.loads(json.loads(value)["state"]) == table_state()
    except (ValueError, KeyError, TypeError):
        return False


def ui_link(experiment_id: str, tracking_uri: str = "") -> str:
    """The address of the experiment's runs table with the scores view: on the tracking server when the
    URI is one (http/https), else on `make ui`'s."""
    base = tracking_uri.rstrip("/") if tracking_uri.startswith(("http://", "https://")) else UI_ADDRESS
    query = f"workflowType=machine_learning&viewStateShareKey={quote(VIEW_KEY)}"
    return f"{base}/#/experiments/{quote(str(experiment_id))}/runs?{query}"
