"""Bad input and faults, tried as a demanding user would: each is one line naming the key or file, exit
code 2, and nothing built, trained or logged before it (docs/reliability.md lists them all)."""

from __future__ import annotations

import os
import socket
import subprocess
import sys

import pytest

from addressee.config import compose
from addressee.errors import AddresseeError
from addressee.paths import PROJECT_DIR
from addressee.training.run import train

FAST = ["fusion=pose", "trainer.max_epochs=1", "trainer.limit_train_batches=2", "trainer.limit_val_batches=1"]


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("seed=abc", "seed: must be a whole number ≥ 0, not 'abc'"),
        ("data.val_per_class=-3", "data.val_per_class: must be a number of sequences ≥ 0, not -3"),
        ("data.batch_size=0", "data.batch_size: must be a number of sequences ≥ 1, not 0"),
        ("data.num_workers=abc", "data.num_workers: must be a number of processes ≥ 0, not 'abc'"),
        ("fold=-1", "fold: must be a slot index ≥ 0, not -1"),
        ("fold=7", "fold 7 does not exist: the store has 3 slots"),
        ("trainer.max_epochs=0", "trainer.max_epochs: is 0: the run would test an untrained network"),
        ("checkpoint.resume_from=/nowhere/last.ckpt", "/nowhere/last.ckpt: checkpoint.resume_from: no such file"),
    ],
)
def test_bad_values_are_one_line_before_anything_is_built(tiny_data_overrides, tmp_path, override, message):
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    cfg = compose([*tiny_data_overrides, *FAST, override, f"logger.tracking_uri={uri}", f"output_dir={tmp_path / 'r'}"])
    with pytest.raises(AddresseeError, match=message.replace("(", r"\(").replace(")", r"\)")) as info:
        train(cfg)
    assert "\n" not in str(info.value)
    if override.startswith("fold=7"):
        return  # found while the data is built; the others before
    assert not (tmp_path / "r").exists() and not (tmp_path / "mlflow.db").exists()


def test_a_face_size_below_the_cnns_minimum(tiny_data_overrides, tmp_path):
    cfg = compose([*tiny_data_overrides, "fusion=face", "input.image_size=7", "logger=none", f"output_dir={tmp_path}"])
    with pytest.raises(AddresseeError, match="input.image_size: is 7: the face CNN's convolutions need at least 26"):
        train(cfg)


def test_a_single_slot_corpus_says_there_is_no_training_slot(tmp_path):
    cfg = compose(["data.synthetic.n_slots=1", "data.synthetic.scale=0.05", f"data.path={tmp_path}", "logger=none",
                   f"output_dir={tmp_path / 'r'}"])  # fmt: skip
    with pytest.raises(
        AddresseeError, match="has 1 slot.s. and fold 0 holds out slot 0, so no slot is left to train on"
    ):
        train(cfg)


def test_resuming_from_weights_or_another_network(tiny_data_overrides, tmp_path):
    """A weights.pt is not a full-state checkpoint; another fusion's checkpoint does not fit (one line, not
    48 lines of size mismatch)."""
    common = [*tiny_data_overrides, *FAST, "logger=none"]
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
        [*tiny_data_overrides, *FAST, f"logger.tracking_uri=sqlite:///{tmp_path}/mlflow.db", f"output_dir={tmp_path}"]
    )
    with pytest.raises(
        AddresseeError, match="the MLflow store cannot be opened or written \\(file is not a database\\)"
    ):
        train(cfg)


def test_a_full_disk_while_saving_weights_leaves_no_truncated_file(tiny_data_overrides, tmp_path, monkeypatch):
    import errno

    def full(state, path, *args, **kwargs):
        with open(path, "wb") as f:
            f.write(b"trunc")  # as a full disk leaves it
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr("addressee.training.run.torch.save", full)
    cfg = compose([*tiny_data_overrides, *FAST, "logger=none", f"output_dir={tmp_path / 'r'}"])
    with pytest.raises(AddresseeError, match="weights.pt: no space left on the device while writing"):
        train(cfg)
    assert not (tmp_path / "r" / "weights.pt").exists()
    assert not [p for p in (tmp_path / "r").iterdir() if p.name.startswith(".weights")]


def closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run_train(*overrides: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(PROJECT_DIR / "train.py"), *overrides],
        capture_output=True,
        text=True,
        env={**os.environ, **(env or {})},
        timeout=300,
    )


def test_an_unreachable_tracking_server_stops_the_run_at_once(tiny_data_overrides, tmp_path):
    """One line naming the URI within seconds, before any data is built (was: 255 s of retries)."""
    uri = f"http://127.0.0.1:{closed_port()}"
    done = run_train(*tiny_data_overrides, *FAST, env={"MLFLOW_TRACKING_URI": uri, "ADDRESSEE_OUTPUTS": str(tmp_path)})
    assert done.returncode == 2
    assert done.stderr.strip().splitlines()[-1].startswith(f"error: {uri}: the MLflow tracking server is not reachable")
    assert not list(tmp_path.glob("runs/*/config.yaml"))  # no run folder of ours: nothing was built


def test_an_outputs_folder_that_cannot_be_made(tmp_path):
    (tmp_path / "file").write_text("x")
    done = run_train("logger=none", env={"ADDRESSEE_OUTPUTS": str(tmp_path / "file" / "out")})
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


@pytest.mark.parametrize(("signum", "code"), [(15, 143), (2, 130)])
def test_sigterm_and_ctrl_c_mark_the_run_killed_and_exit_non_zero(tiny_data_overrides, tmp_path, signum, code):
    """SIGTERM (what SLURM and `kill` send) or Ctrl-C mid-training: exit 128 + signal, the MLflow run KILLED
    (was: SIGTERM exited 0 with no results; Ctrl-C was recorded FAILED `SystemExit: 1`)."""
    import signal
    import time

    from mlflow import MlflowClient

    uri = f"sqlite:///{tmp_path}/mlflow.db"
    overrides = ["fusion=late", "input.image_size=64", "trainer.max_epochs=50", "trainer.enable_progress_bar=false"]
    command = [
        sys.executable,
        str(PROJECT_DIR / "train.py"),
        *tiny_data_overrides,
        *overrides,
        f"output_dir={tmp_path / 'r'}",
    ]
    env = {**os.environ, "MLFLOW_TRACKING_URI": uri, "ADDRESSEE_OUTPUTS": str(tmp_path)}
    process = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not (tmp_path / "r" / "config.yaml").exists() and time.monotonic() < deadline:  # training has begun
        time.sleep(0.5)
    time.sleep(3)
    process.send_signal(signum)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == code, stderr[-2000:]
    assert f"stopped by {signal.Signals(signum).name}: MLflow run" in stderr
    (run,) = MlflowClient(uri).search_runs([MlflowClient(uri).get_experiment_by_name("addressee").experiment_id])
    assert run.info.status == "KILLED" and run.data.tags["error"] == f"Interrupted: {signal.Signals(signum).name}"
    assert not (tmp_path / "r" / "weights.pt").exists()
