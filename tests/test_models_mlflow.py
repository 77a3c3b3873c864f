"""Trained models in MLflow: a tiny run through the real `python train.py` logs its weights as an MLflow
model; `python -m addressee.tracking register` makes it a registered version; `registry.model_folder` brings
either back as config.yaml + weights.pt, and says in one sentence when it cannot."""

from __future__ import annotations

import os
import shutil
import socket

import mlflow
import numpy as np
import pandas as pd
import pytest
import torch
from helpers import FAST_POSE, new_store, run_train
from hydra import compose as hydra_compose
from hydra import initialize_config_dir
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from mlflow import MlflowClient
from omegaconf import OmegaConf, open_dict

from addressee import tracking
from addressee.config import compose
from addressee.errors import AddresseeError
from addressee.models import registry
from addressee.paths import CONF_DIR
from addressee.serving import StreamingEstimator
from addressee.tracking import __main__ as tracking_cli
from addressee.training import sweep_runs
from addressee.training.build import build_datamodule, build_module
from addressee.training.run import log_model_wanted


@pytest.fixture(scope="module")
def trained(tiny_data_overrides, tmp_path_factory):
    """A pose-only run (1.3 MB of weights) with `checkpoint.log_model` left at auto: on, for a single run."""
    out = tmp_path_factory.mktemp("logged")
    uri = new_store(out / "mlflow.db")
    result = run_train(
        *tiny_data_overrides,
        *FAST_POSE,
        f"output_dir={out}/run",
        f"logger.artifact_location={out}/artifacts",
        "trainer.enable_progress_bar=false",
        env={"MLFLOW_TRACKING_URI": uri, "ADDRESSEE_OUTPUTS": str(out)},
        cwd=out,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    client = MlflowClient(uri)
    (run,) = client.search_runs([client.get_experiment_by_name("addressee").experiment_id])
    return out, uri, run, result.stdout


@pytest.fixture
def store(trained, monkeypatch):
    """The trained run's store as the tracking URI in effect, and a fresh model cache."""
    out, uri, run, _ = trained
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    monkeypatch.setenv("ADDRESSEE_OUTPUTS", str(out))
    for folder in (out / "models").glob("*"):
        if folder.is_dir():
            shutil.rmtree(folder)
    yield out, uri, run
    mlflow.set_tracking_uri(None)  # registering set MLflow's global URI (and its env var) to this store


def assert_same_weights(folder, run_folder):
    assert OmegaConf.load(folder / "config.yaml") == OmegaConf.load(run_folder / "config.yaml")
    a, b = torch.load(folder / "weights.pt"), torch.load(run_folder / "weights.pt")
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


@pytest.mark.slow
def test_single_run_logs_its_model_and_stays_finished(trained):
    out, uri, run, stdout = trained
    client = MlflowClient(uri)
    assert run.info.status == "FINISHED"  # the fluent run used for logging did not change it
    model = registry.run_model(client, run)
    assert model is not None and model.name == "model" and model.source_run_id == run.info.run_id
    assert f"MLflow model: models:/{model.model_id} of run {run.info.run_id}" in stdout
    files = {a.path for a in client.list_logged_model_artifacts(model.model_id, "artifacts")}
    assert files == {"artifacts/config.yaml", "artifacts/weights.pt"}
    assert {a.path for a in client.list_artifacts(run.info.run_id)} >= {"predictions.csv", "config.yaml"}


@pytest.mark.slow
def test_runs_uri_gives_the_run_folders_weights(store):
    out, _, run = store
    folder = registry.model_folder(f"runs:/{run.info.run_id}")
    assert folder.parent == out / "models"
    assert sorted(p.name for p in folder.iterdir()) == ["config.yaml", "weights.pt"]
    assert_same_weights(folder, out / "run")
    assert not [p for p in folder.parent.iterdir() if p.name.startswith(".")]  # no temporary folder left
    (folder / "weights.pt").write_bytes(b"cached")  # a complete folder is reused, not downloaded again
    assert registry.model_folder(f"runs:/{run.info.run_id}/model") == folder
    assert (folder / "weights.pt").read_bytes() == b"cached"


@pytest.mark.slow
def test_register_then_models_uri_gives_the_same(store, capsys):
    out, uri, run = store
    tracking_cli.main(["register", "--run", run.info.run_id, "--name", "tiny-pose"])
    printed = capsys.readouterr().out.strip()
    assert printed.startswith("registered models:/tiny-pose/1 (run " + run.info.run_id + ", test/sequence/f1_weighted ")
    version = MlflowClient(uri).get_model_version("tiny-pose", "1")
    model = registry.run_model(MlflowClient(uri), run)
    assert version.run_id == run.info.run_id and version.source == f"models:/{model.model_id}"
    assert_same_weights(registry.model_folder("models:/tiny-pose/1"), out / "run")
    tracking_cli.main(["register", "--run", run.info.run_id, "--name", "tiny-pose"])  # an existing name: a new version
    assert capsys.readouterr().out.startswith("registered models:/tiny-pose/2 ")


@pytest.mark.slow
def test_streaming_estimator_from_runs_and_models_uris(store):
    """`StreamingEstimator.from_run` on all three forms of a run: the same network, the same answers."""
    out, _, run = store
    tracking_cli.main(["register", "--run", run.info.run_id, "--name", "tiny-serving"])
    people = [np.array([[x + i % 3, 20 + 4 * i, 0.9] for i in range(18)], np.float32) for x in (30, 90)]
    image = np.full((96, 128, 3), 90, np.uint8)
    answers = []
    for source in (out / "run", f"runs:/{run.info.run_id}", "models:/tiny-serving/1"):
        estimator = StreamingEstimator.from_run(source)
        estimator.speech("left", 0.0)
        estimates = [e for k in range(12) for e in estimator.push(image, 80.0 * k, people)]
        answers.append([e.probs for e in estimates])
        reference = torch.load(out / "run" / "weights.pt")
        assert all(torch.equal(v, reference[k]) for k, v in estimator.model.state_dict().items())
    assert len(answers[0]) == 1 and answers[0] == answers[1] == answers[2]


@pytest.mark.slow
def test_pyfunc_predicts_what_the_tested_module_predicts(store, tiny_data_overrides):
    """The MLflow model, loaded by MLflow alone, against the LightningModule's evaluation path on real
    test sequences of the run's fold."""
    out, _, run = store
    model = registry.run_model(MlflowClient(os.environ["MLFLOW_TRACKING_URI"]), run)
    pyfunc = mlflow.pyfunc.load_model(f"models:/{model.model_id}")
    cfg = OmegaConf.load(out / "run" / "config.yaml")
    dm = build_datamodule(cfg, quiet=True)
    dm.setup("test")
    batch = next(iter(dm.test_dataloader()))
    module = build_module(cfg)
    module.net.load_state_dict(torch.load(out / "run" / "weights.pt"))
    module.eval()
    with torch.no_grad():
        expected = module(*module._inputs(batch)).exp().numpy()
    inputs = {"faces": batch["faces"].numpy(), "poses": batch["poses"].numpy()}
    got = pyfunc.predict(inputs)
    assert list(got.columns) == ["prob_ROBOT", "prob_LEFT", "prob_RIGHT"]
    np.testing.assert_allclose(got.to_numpy(), expected, rtol=1e-5, atol=1e-6)
    table = pd.DataFrame({"faces": list(inputs["faces"]), "poses": list(inputs["poses"])})  # one sequence a row
    np.testing.assert_allclose(pyfunc.predict(table).to_numpy(), expected, rtol=1e-5, atol=1e-6)
    assert pyfunc.metadata.get_input_schema().input_names() == ["faces", "poses"]


@pytest.mark.slow
def test_register_best_run_of_a_sweep(store, capsys):
    """The FINISHED child with the highest metric among those with a model; a better one without a model,
    and a failed one, are passed over."""
    _, uri, run = store
    client = MlflowClient(uri)
    exp_id = run.info.experiment_id
    parent = sweep_runs.create_parent(client, exp_id, "picked", None)
    client.set_tag(run.info.run_id, tracking.PARENT_TAG, parent)
    score = run.data.metrics[sweep_runs.DEFAULT_METRIC]
    for status, bonus in (("FINISHED", 0.1), ("FAILED", 0.2)):
        other = client.create_run(exp_id, tags={tracking.PARENT_TAG: parent}).info.run_id
        client.log_metric(other, sweep_runs.DEFAULT_METRIC, score + bonus)
        client.set_terminated(other, status)
    tracking_cli.main(["register", "--sweep", "picked", "--name", "best"])
    assert capsys.readouterr().out.strip() == (
        f"registered models:/best/1 (run {run.info.run_id}, {sweep_runs.DEFAULT_METRIC} {score:.4f})"
    )
    empty = sweep_runs.create_parent(client, exp_id, "no-models", None)
    client.set_terminated(client.create_run(exp_id, tags={tracking.PARENT_TAG: empty}).info.run_id, "FINISHED")
    for args, message in (
        (["--sweep", "no-models"], "sweep no-models: none of its 1 finished runs logged a model"),
        (["--sweep", "never-ran"], "sweep never-ran: no such sweep in experiment addressee"),
        (["--run", "0" * 32], f"runs:/{'0' * 32}: no such run or model"),
    ):
        with pytest.raises(SystemExit) as exited:
            tracking_cli.main(["register", *args, "--name", "best"])
        assert exited.value.code == 2
        assert capsys.readouterr().err.startswith(f"error: {message}")


@pytest.mark.slow
def test_errors_name_the_uri_and_the_problem(store):
    _, uri, run = store
    client = MlflowClient(uri)
    bare = client.create_run(run.info.experiment_id).info.run_id  # a run that logged no model
    cases = {
        f"runs:/{'0' * 32}": "no such run or model",
        "models:/no-such-model/1": "no such run or model",
        f"runs:/{bare}": "it was trained with checkpoint.log_model=false",
        "models:/": "is not runs:/<run_id> or models:/<name>/<version>",
    }
    for source, problem in cases.items():
        with pytest.raises(AddresseeError, match="pass its run folder" if "log_model" in problem else None) as err:
            registry.model_folder(source)
        assert err.value.where == source and problem in err.value.problem


def test_unreachable_server_fails_fast(monkeypatch):
    with socket.socket() as sock:  # a port nobody listens on
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"http://127.0.0.1:{port}")  # MLflow's own retries left as they are:
    with pytest.raises(AddresseeError) as err:  # the health check refuses before the client's minutes of retries
        registry.model_folder("runs:/0123456789abcdef")
    assert err.value.where == f"http://127.0.0.1:{port}"
    assert err.value.problem.startswith("the MLflow tracking server is not reachable")
    assert "logger=none" not in err.value.problem  # training's advice, not this command's


def test_log_model_auto_is_off_in_a_sweep_or_multirun():
    assert log_model_wanted(compose([]))  # a single run: on
    assert not log_model_wanted(compose(["sweep.name=exp1"]))
    assert log_model_wanted(compose(["sweep.name=exp1", "checkpoint.log_model=true"]))  # asked for: on
    assert not log_model_wanted(compose(["checkpoint.log_model=false"]))
    assert not log_model_wanted(compose(["checkpoint.save=false", "checkpoint.log_model=true"]))  # no weights
    assert not log_model_wanted(compose(["logger=none", "checkpoint.log_model=true"]))  # no MLflow
    with pytest.raises(AddresseeError, match="must be auto, true or false"):
        log_model_wanted(compose(["checkpoint.log_model=sometimes"]))
    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        cfg = hydra_compose("config", return_hydra_config=True)
    with open_dict(cfg):
        cfg.hydra.mode = RunMode.MULTIRUN
    HydraConfig.instance().set_config(cfg)
    try:
        assert not log_model_wanted(cfg)  # a job of `python train.py -m …`: off
    finally:
        HydraConfig.instance().cfg = None
