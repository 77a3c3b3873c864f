"""Bad input and faults, tried as a demanding user would: each is one line naming the key or file, exit
code 2, and nothing built, trained or logged before it (docs/reliability.md lists them all)."""

from __future__ import annotations

import json
import os
import signal
import subprocess

import pytest
from helpers import FAST_POSE, MlflowServer, closed_port, new_store, run_train, train_command, wait_for
from launcher import run_python

from addressee.config import compose
from addressee.errors import AddresseeError
from addressee.training.run import train


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("seed=abc", "seed: must be a whole number ≥ 0, not 'abc'"),
        ("data.val_per_class=-3", "data.val_per_class: must be a number of sequences ≥ 0, not -3"),
        ("data.batch_size=0", "data.batch_size: must be a number of sequences ≥ 1, not 0"),
        ("data.num_workers=abc", "data.num_workers: must be a number of processes ≥ 0, not 'abc'"),
        ("fold=-1", "fold: must be a slot index ≥ 0, not -1"),
        pytest.param("fold=7", "fold 7 does not exist: the store has 3 slots", marks=pytest.mark.slow),  # builds data
        ("trainer.max_epochs=0", "trainer.max_epochs: is 0: the run would test an untrained network"),
        ("checkpoint.resume_from=/nowhere/last.ckpt", "/nowhere/last.ckpt: checkpoint.resume_from: no such file"),
        ("evaluation.explain=maybe", "evaluation.explain: must be true or false, not 'maybe'"),
    ],
)
def test_bad_values_are_one_line_before_anything_is_built(tiny_data_overrides, tmp_path, override, message):
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    cfg = compose(
        [*tiny_data_overrides, *FAST_POSE, override, f"logger.tracking_uri={uri}", f"output_dir={tmp_path / 'r'}"]
    )
    with pytest.raises(AddresseeError, match=message.replace("(", r"\(").replace(")", r"\)")) as info:
        train(cfg)
    assert "\n" not in str(info.value)
    if override.startswith("fold=7"):
        return  # found while the data is built; the others before
    assert not (tmp_path / "r").exists() and not (tmp_path / "mlflow.db").exists()


def test_a_face_size_below_the_cnns_minimum(tiny_data_overrides, tmp_path):
    cfg = compose([*tiny_data_overrides, "fusion=face", "input.image_size=7", "logger=none", f"output_dir={tmp_path}"])
    message = r"^model.face: image_size 7 is below the face CNN.s minimum of 26 pixels \(input.image_size sets it\)$"
    with pytest.raises(AddresseeError, match=message):
        train(cfg)


def test_a_single_slot_corpus_says_there_is_no_training_slot(tmp_path):
    cfg = compose(["data.synthetic.n_slots=1", "data.synthetic.scale=0.05", f"data.path={tmp_path}", "logger=none",
                   f"output_dir={tmp_path / 'r'}"])  # fmt: skip
    with pytest.raises(
        AddresseeError, match="has 1 slot.s. and fold 0 holds out slot 0, so no slot is left to train on"
    ):
        train(cfg)


@pytest.mark.slow
def test_resuming_from_weights_or_another_network(tiny_data_overrides, tmp_path):
    """A weights.pt is not a full-state checkpoint; another fusion's checkpoint does not fit (one line, not
    48 lines of size mismatch)."""
    common = [*tiny_data_overrides, *FAST_POSE, "logger=none"]
    train(compose([*common, "checkpoint.full_state=true", f"output_dir={tmp_path / 'a'}"]))
    for path, fusion, message in [
        (tmp_path / "a" / "weights.pt", "pose", "is network weights only \\(a weights.pt\\)"),
        (tmp_path / "a" / "checkpoints" / "last.ckpt", "late", "was saved by another network: .* tensors do not fit"),
    ]:
        overrides = [
            f"fusion={fusion}",
            "input.image_size=32",
            f"checkpoint.resume_from={path}",
            f"output_dir={tmp_path}/b",
        ]
        cfg = compose([*common, *overrides])
        with pytest.raises(AddresseeError, match=message) as info:
            train(cfg)
        assert "\n" not in str(info.value)


def test_a_corrupt_mlflow_database(tiny_data_overrides, tmp_path):
    (tmp_path / "mlflow.db").write_text("not a database")
    cfg = compose(
        [
            *tiny_data_overrides,
            *FAST_POSE,
            f"logger.tracking_uri=sqlite:///{tmp_path}/mlflow.db",
            f"output_dir={tmp_path}",
        ]
    )
    with pytest.raises(
        AddresseeError, match="the MLflow store cannot be opened or written \\(file is not a database\\)"
    ):
        train(cfg)


@pytest.mark.slow
def test_a_full_disk_while_saving_weights_leaves_no_truncated_file(tiny_data_overrides, tmp_path, monkeypatch):
    import errno

    def full(state, path, *args, **kwargs):
        with open(path, "wb") as f:
            f.write(b"trunc")  # as a full disk leaves it
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr("addressee.training.run.torch.save", full)
    cfg = compose([*tiny_data_overrides, *FAST_POSE, "logger=none", f"output_dir={tmp_path / 'r'}"])
    with pytest.raises(AddresseeError, match="weights.pt: no space left on the device while writing"):
        train(cfg)
    assert not (tmp_path / "r" / "weights.pt").exists()
    assert not [p for p in (tmp_path / "r").iterdir() if p.name.startswith(".weights")]


@pytest.mark.slow
def test_an_unreachable_tracking_server_stops_the_run_at_once(tiny_data_overrides, tmp_path):
    """One line naming the URI within seconds, before any data is built (was: 255 s of retries)."""
    uri = f"http://127.0.0.1:{closed_port()}"
    done = run_train(
        *tiny_data_overrides,
        *FAST_POSE,
        timeout=300,
        env={"MLFLOW_TRACKING_URI": uri, "ADDRESSEE_OUTPUTS": str(tmp_path)},
    )
    assert done.returncode == 2
    assert done.stderr.strip().splitlines()[-1].startswith(f"error: {uri}: the MLflow tracking server is not reachable")
    assert not list(tmp_path.glob("runs/*/config.yaml"))  # no run folder of ours: nothing was built


@pytest.mark.slow
def test_an_outputs_folder_that_cannot_be_made(tmp_path):
    (tmp_path / "file").write_text("x")
    done = run_train("logger=none", env={"ADDRESSEE_OUTPUTS": str(tmp_path / "file" / "out")}, timeout=300)
    assert done.returncode == 2
    assert (
        done.stderr.strip()
        == f"error: {tmp_path / 'file' / 'out'}: cannot be made: part of its path is a file, not a folder"
    )


def test_errors_survive_pickling():
    """A worker process's AddresseeError reaches the parent whole (jobs > 1, launchers)."""
    import pickle

    err = pickle.loads(pickle.dumps(AddresseeError("a/b.mp4", "is not a readable video")))
    assert isinstance(err, AddresseeError) and str(err) == "a/b.mp4: is not a readable video"


@pytest.mark.slow
@pytest.mark.parametrize(("signum", "code"), [(15, 143), (2, 130)])
def test_sigterm_and_ctrl_c_mark_the_run_killed_and_exit_non_zero(tiny_data_overrides, tmp_path, signum, code):
    """SIGTERM (what SLURM and `kill` send) or Ctrl-C mid-training: exit 128 + signal, the MLflow run KILLED
    (was: SIGTERM exited 0 with no results; Ctrl-C was recorded FAILED `SystemExit: 1`)."""

    from mlflow import MlflowClient

    uri = new_store(tmp_path / "mlflow.db")
    overrides = ["fusion=late", "input.image_size=64", "trainer.max_epochs=50", "trainer.enable_progress_bar=false"]
    command = train_command(*tiny_data_overrides, *overrides, f"output_dir={tmp_path / 'r'}")
    env = {**os.environ, "MLFLOW_TRACKING_URI": uri, "ADDRESSEE_OUTPUTS": str(tmp_path)}
    process = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    journal = tmp_path / "r" / "metrics.jsonl"  # the logger journals each logging call: steps have been trained
    wait_for(journal.exists, 120, f"{journal} (training under way)", process=process)
    process.send_signal(signum)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == code, stderr[-2000:]
    assert f"stopped by {signal.Signals(signum).name}: MLflow run" in stderr
    (run,) = MlflowClient(uri).search_runs([MlflowClient(uri).get_experiment_by_name("addressee").experiment_id])
    assert run.info.status == "KILLED", stderr[-3000:]
    assert run.data.tags["error"] == f"Interrupted: {signal.Signals(signum).name}"
    assert not (tmp_path / "r" / "weights.pt").exists()


@pytest.mark.slow
def test_two_runs_starting_at_once_on_a_new_sqlite_store(tiny_data_overrides, tmp_path):
    """Both finish (was: `table latest_metrics already exists`, one run lost); the experiment opens in the
    MLflow UI's model-training view, and each run carries a description."""
    from mlflow import MlflowClient

    from addressee import tracking

    env = {**os.environ, "ADDRESSEE_OUTPUTS": str(tmp_path)}
    env.pop("MLFLOW_TRACKING_URI", None)  # the default store, outputs/mlflow.db: new
    command = train_command(*tiny_data_overrides, *FAST_POSE, "checkpoint.save=false")
    runs = [subprocess.Popen([*command, f"fold={k}"], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True) for k in (0, 1)]  # fmt: skip
    for process in runs:
        _, stderr = process.communicate(timeout=300)
        assert process.returncode == 0, stderr[-2000:]
    client = MlflowClient(f"sqlite:///{tmp_path}/mlflow.db")
    experiment = client.get_experiment_by_name("addressee")
    assert experiment.tags[tracking.KIND_TAG] == tracking.MODEL_TRAINING
    found = client.search_runs([experiment.experiment_id])
    assert sorted(r.data.params["fold"] for r in found) == ["0", "1"]
    assert all(r.info.status == "FINISHED" and "fusion" in r.data.tags[tracking.NOTE_TAG] for r in found)


@pytest.mark.slow
def test_the_tracking_server_going_away_mid_run(tiny_data_overrides, tmp_path):
    """The server is stopped mid-run: the run finishes (exit 0) with every result in its folder and one line
    saying what MLflow missed; `python -m addressee.tracking sync` logs it once the server is back, and a
    second sync logs nothing."""
    from mlflow import MlflowClient

    server = MlflowServer(tmp_path)
    server.start()
    env = {**os.environ, "MLFLOW_TRACKING_URI": server.uri, "ADDRESSEE_OUTPUTS": str(tmp_path)}
    run = tmp_path / "run"
    epochs = 3
    overrides = ["fusion=late", "input.image_size=48", f"trainer.max_epochs={epochs}", "callbacks/stopping=none",
                 "trainer.enable_progress_bar=false", "checkpoint.save=false", f"output_dir={run}"]  # fmt: skip
    command = train_command(*tiny_data_overrides, *overrides)
    try:
        process = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        journal = run / "metrics.jsonl"
        wait_for(journal.exists, 120, f"{journal} (a logging call made)", process=process)
        # the run is paused while the server stops, so that the server is gone mid-run however short the run
        process.send_signal(signal.SIGSTOP)
        try:
            server.stop()
        finally:
            process.send_signal(signal.SIGCONT)
        stdout, stderr = process.communicate(timeout=300)
    finally:
        if server.process.poll() is None:
            server.stop()
    assert process.returncode == 0, stderr[-3000:]
    assert "could not be logged" in stderr and "python -m addressee.tracking sync" in stderr.strip().splitlines()[-1]
    for name in ("predictions.csv", "confusion.png", "config.yaml", "run.json", "metrics.jsonl"):
        assert (run / name).is_file(), name
    server.start()
    try:
        sync = ["-m", "addressee.tracking", "sync", str(run)]
        first = run_python(*sync, env=env, timeout=300)
        assert first.returncode == 0, first.stderr[-2000:]
        second = run_python(*sync, env=env, timeout=300)
        assert second.returncode == 0 and "nothing was missing" in second.stdout, second.stdout + second.stderr[-2000:]
        client = MlflowClient(server.uri)
        logged = client.get_run(json.loads((run / "run.json").read_text())["run_id"])
        assert logged.info.status == "FINISHED"
        assert logged.data.params["fusion"] == "late"
        assert len(client.get_metric_history(logged.info.run_id, "train/loss")) == epochs  # one per epoch
        assert 0 <= logged.data.metrics["test/sequence/f1_weighted"] <= 1
        assert {a.path for a in client.list_artifacts(logged.info.run_id)} >= {"predictions.csv", "confusion.png"}
    finally:
        server.stop()


@pytest.mark.slow
def test_two_processes_score_the_same_weights_exactly_as_one(tiny_data_overrides, tmp_path):
    """`trainer=ddp` (2 CPU processes, gloo) testing the weights one process trained gives exactly the same
    predictions.csv and scores (every rank's share gathered, the distributed sampler's repeats dropped);
    one MLflow run, written by one process. (was: 16 of 31 rows, a different F1 on each rank)"""
    from mlflow import MlflowClient

    common = [*tiny_data_overrides, "fusion=pose", "trainer.enable_progress_bar=false", "trainer.max_epochs=2"]
    first = run_train(*common, "logger=none", "checkpoint.full_state=true", f"output_dir={tmp_path / 'a'}", timeout=300)
    assert first.returncode == 0, first.stderr[-2000:]
    last = tmp_path / "a" / "checkpoints" / "last.ckpt"
    uri = new_store(tmp_path / "mlflow.db")
    tables, scores = {}, {}
    for name, trainer in (("one", "trainer=cpu"), ("two", "trainer=ddp")):  # resumes at the end: tests only
        done = run_train(*common, trainer, f"checkpoint.resume_from={last}", f"output_dir={tmp_path / name}",
                         env={"MLFLOW_TRACKING_URI": uri, "ADDRESSEE_OUTPUTS": str(tmp_path)}, timeout=300)  # fmt: skip
        assert done.returncode == 0, done.stderr[-3000:]
        assert done.stdout.count("results — ") == 1  # one process prints
        tables[name] = (tmp_path / name / "predictions.csv").read_bytes()
        client = MlflowClient(uri)
        runs = client.search_runs([client.get_experiment_by_name("addressee").experiment_id])
        scores[name] = {k: v for k, v in runs[0].data.metrics.items() if k.startswith("test/")}
        assert len(runs) == len(scores)  # exactly one MLflow run per training job
    assert tables["one"] == tables["two"] and tables["one"].count(b"\n") == 32  # 31 sequences + header
    assert scores["one"] == scores["two"] and len(scores["one"]) > 10


def test_ddp_presets_compose_and_keep_the_global_batch(tiny_data_overrides):
    from addressee.training.build import build_datamodule, processes

    cfg = compose(["trainer=gpu_ddp"])
    assert cfg.trainer.strategy == "ddp" and cfg.trainer.accelerator == "gpu" and cfg.trainer.devices == 2
    cfg = compose([*tiny_data_overrides, "trainer=ddp"])
    assert processes(cfg) == 2 and build_datamodule(cfg).batch_size == 5  # 2 × 5 = the paper's 10
    with pytest.raises(AddresseeError, match="data.batch_size: is 10, which does not split over 3 processes"):
        build_datamodule(compose([*tiny_data_overrides, "trainer=ddp", "trainer.devices=3"]))


def test_sync_refuses_what_it_cannot_log(tmp_path):
    from addressee.training.journal import write_run_record
    from addressee.training.sync import sync

    with pytest.raises(AddresseeError, match="has no run.json"):
        sync(tmp_path)
    write_run_record(tmp_path, "abc", f"sqlite:///{tmp_path}/mlflow.db", "1")
    with pytest.raises(AddresseeError, match="holds no predictions.csv: the run did not finish testing"):
        sync(tmp_path)


def test_sync_takes_a_value_logged_a_millisecond_apart_for_the_same(tmp_path):
    """The journal and MLflow's logger each read the clock for one logging call: a value the server got
    before it went away must not be logged again because its timestamp differs by a millisecond."""
    from mlflow import MlflowClient

    from addressee.tracking import prepare_store
    from addressee.training.journal import JOURNAL, write_run_record
    from addressee.training.sync import sync

    uri = new_store(tmp_path / "mlflow.db")
    exp_id = prepare_store(uri, "addressee")
    client = MlflowClient(uri)
    run_id = client.create_run(exp_id).info.run_id
    client.log_metric(run_id, "train/loss", 0.5, timestamp=1000, step=0)  # what the server received
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "predictions.csv").write_text("slot\n")
    write_run_record(folder, run_id, uri, exp_id)
    lines = [{"step": 0, "timestamp": 1001, "metrics": {"train/loss": 0.5, "val/loss": 0.7}},
             {"step": 1, "timestamp": 2001, "metrics": {"train/loss": 0.4}}]  # fmt: skip
    (folder / JOURNAL).write_text("".join(json.dumps(line) + "\n" for line in lines))
    assert sync(folder)["metrics"] == 2  # val/loss at step 0, train/loss at step 1
    assert [(m.step, m.value) for m in client.get_metric_history(run_id, "train/loss")] == [(0, 0.5), (1, 0.4)]
    assert sync(folder)["metrics"] == 0
