"""The MLflow UI opens on the scores: after a training run, the address `make ui` prints (`python -m
addressee.tracking link`) shows, in a real headless browser with a fresh profile, the experiment's runs
table with the three weighted F1 columns holding the run's values, and the fusion, head, model and fold
columns. Debian's Chromium (`make browser`) driven by Playwright; the screenshot is kept under outputs/."""

from __future__ import annotations

import os
import shutil

import pytest
from helpers import FAST_POSE, MlflowServer, new_store, run_train
from launcher import run_python
from mlflow import MlflowClient

from addressee.evaluation.keys import level_key
from addressee.paths import PROJECT_DIR, outputs_dir
from addressee.tracking import view

CHROMIUM = os.environ.get("CHROMIUM", "/usr/bin/chromium")
#: The UI's own first-visit panel (its assistant) narrows the table: a new user closes it once, as here.
NO_ASSISTANT = (
    "localStorage.setItem('mlflow.assistant.fab.autoOpenedOnFirstLoad_v1', 'true');"
    "localStorage.setItem('mlflow.assistant.panelOpen_v1', 'false');"
)


def test_the_view_names_the_keys_the_runs_log():
    assert view.SCORE_METRICS == tuple(level_key(level) for level in ("sequence", "utterance", "first"))
    assert view.is_current(view.view_tag_value()) and not view.is_current('{"state": "{}"}')
    query = "workflowType=machine_learning&viewStateShareKey=scores"
    assert view.ui_link("7") == f"{view.UI_ADDRESS}/#/experiments/7/runs?{query}"
    assert view.ui_link("7", "http://host:5001/") == f"http://host:5001/#/experiments/7/runs?{query}"


@pytest.mark.slow
def test_the_link_make_ui_prints_opens_the_runs_table_with_the_scores(tiny_data_overrides, tmp_path):
    from playwright.sync_api import sync_playwright

    assert shutil.which(CHROMIUM), f"{CHROMIUM} is missing: make browser installs it"
    store = new_store(tmp_path / "mlflow.db")
    env = {"MLFLOW_TRACKING_URI": store}
    trained = run_train(*tiny_data_overrides, *FAST_POSE, f"output_dir={tmp_path / 'run'}", env=env)
    assert trained.returncode == 0, trained.stderr[-3000:]
    client = MlflowClient(store)
    (run,) = client.search_runs([client.get_experiment_by_name("addressee").experiment_id])
    server = MlflowServer(tmp_path, backend=store)
    server.start()
    try:
        printed = run_python("-m", "addressee.tracking", "link", env={**os.environ, "MLFLOW_TRACKING_URI": server.uri},
                             cwd=PROJECT_DIR, timeout=120)  # fmt: skip
        assert printed.returncode == 0, printed.stderr
        link = printed.stdout.strip()
        assert link.startswith(f"{server.uri}/#/experiments/") and "viewStateShareKey=scores" in link
        assert link in trained.stdout.replace("127.0.0.1:5000", server.uri.removeprefix("http://"))
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(
                executable_path=CHROMIUM, args=["--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"]
            )
            context = browser.new_context(viewport={"width": 1800, "height": 600})  # a fresh profile
            context.add_init_script(NO_ASSISTANT)
            page = context.new_page()
            page.goto(link)
            cells = {}
            for metric in view.SCORE_METRICS:
                col = view.column("metrics", metric)
                page.wait_for_selector(f".ag-header-cell[col-id='{col}']", timeout=60_000)
                page.wait_for_selector(f".ag-center-cols-container .ag-cell[col-id='{col}']", timeout=60_000)
                cells[metric] = page.inner_text(f".ag-center-cols-container .ag-cell[col-id='{col}']")
            for param in view.RUN_PARAMS:
                col = view.column("params", param)
                cells[param] = page.inner_text(f".ag-center-cols-container .ag-cell[col-id='{col}']")
            shot = outputs_dir() / "browser" / "mlflow_runs_table.png"
            shot.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(shot))
            browser.close()
    finally:
        server.stop()
    for metric in view.SCORE_METRICS:  # the UI shows a metric's value in full
        assert float(cells[metric]) == pytest.approx(run.data.metrics[metric], rel=1e-9), (metric, cells)
    assert {p: cells[p] for p in view.RUN_PARAMS} == {p: run.data.params[p] for p in view.RUN_PARAMS}
    assert shot.stat().st_size > 20_000
