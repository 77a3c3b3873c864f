"""Sweeps that each start from the tiny corpus on their own MLflow database, apart from test_sweeps.py's
trained tiny sweep (so the two files run on different test workers): a failed run, a sweep killed half way
and resumed, the joblib launcher, the submitit launcher with a job killed by the scheduler, the Optuna sweeper,
Exp. 2."""

from __future__ import annotations

import signal
import subprocess

import numpy as np
import pandas as pd
import psutil
import pytest
from helpers import child_processes, wait_for
from mlflow import MlflowClient
from omegaconf import OmegaConf
from sweeper import STABLE_TEST_KEYS, Sweeper

from addressee.training import sweep_runs


@pytest.fixture(scope="module")
def sweeper(tmp_path_factory, tiny_data_overrides) -> Sweeper:
    return Sweeper(tmp_path_factory.mktemp("sweep"), tiny_data_overrides)


@pytest.mark.slow
def test_a_failed_run_is_marked_the_others_finish_and_the_report_flags_it(sweeper, tmp_path):
    result = sweeper.run("sweep.name=broken", "fusion=pose", "fold=0,7,1")  # the tiny corpus has 3 slots
    assert result.returncode == 1
    assert "1 runs of sweep broken failed: pose-three_class-fold7" in result.stderr
    _, parent, runs = sweeper.children("broken")
    assert sorted((r.data.params["fold"], r.info.status) for r in runs) == [
        ("0", "FINISHED"),
        ("1", "FINISHED"),
        ("7", "FAILED"),
    ]
    assert "fold 7 does not exist" in next(r for r in runs if r.info.status == "FAILED").data.tags["error"]
    assert parent.info.status == "FAILED"
    report = sweeper.report("--sweep", "broken", "--out", str(tmp_path / "report"), "--no-log")
    assert report.returncode == 0, report.stderr[-3000:]
    markdown = (tmp_path / "report" / "report.md").read_text()
    assert "⚠ 2 of 3 (fold 7: FAILED)" in markdown
    table2 = pd.read_csv(tmp_path / "report" / "table2.csv")
    assert set(table2["folds"]) == {2}  # averaged over the two folds there are, and flagged above


@pytest.mark.slow
def test_a_sweep_killed_half_way_reruns_only_what_is_missing(sweeper):
    process = subprocess.Popen(
        sweeper.command("sweep.name=killed", "fusion=late", "fold=0,1,2"),
        env=sweeper.env,
        cwd=sweeper.root,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    client = MlflowClient(sweeper.uri)

    def finished_runs() -> list:
        exp = client.get_experiment_by_name("addressee")
        parent = sweep_runs.find_parent(client, exp.experiment_id, "killed") if exp else None
        runs = sweep_runs.children(client, exp.experiment_id, parent.info.run_id) if parent else []
        return [r for r in runs if r.info.status == "FINISHED"]

    finished = wait_for(finished_runs, 600, "the first FINISHED run of sweep killed", process=process, every=0.5)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert 1 <= len(finished) < 3, "the sweep should be killed after its first run"
    _, _, before = sweeper.children("killed")
    done_before = {r.data.params["fold"] for r in before if r.info.status == "FINISHED"}
    result = sweeper.run("sweep.name=killed", "fusion=late", "fold=0,1,2")
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout.count("skipped: this config already finished") == len(done_before)
    assert f"{3 - len(done_before)} runs this time (0 failed)" in result.stdout
    _, _, after = sweeper.children("killed")
    assert sorted(r.data.params["fold"] for r in after if r.info.status == "FINISHED") == ["0", "1", "2"]
    assert all(r.info.status in ("FINISHED", "KILLED") for r in after)  # the interrupted attempt, if any


def check_every_run_and_metric(sweeper: Sweeper, name: str, combos: int) -> None:
    client, parent, runs = sweeper.children(name)
    assert len(runs) == combos and {r.info.status for r in runs} == {"FINISHED"}
    for run in runs:
        missing = [k for k in STABLE_TEST_KEYS if k not in run.data.metrics]
        assert not missing, f"{run.info.run_name} lacks {missing}"
        assert len(client.get_metric_history(run.info.run_id, "train/loss")) == 1  # one epoch
        assert len(client.get_metric_history(run.info.run_id, "val/loss")) == 1


@pytest.mark.slow
def test_two_parallel_joblib_jobs_lose_no_run_and_no_metric(sweeper):
    """SQLite under concurrent writers: the parent (and the schema) is created before the workers start,
    and MLflow's SQLite store waits on its lock; this checks that nothing is lost."""
    result = sweeper.run(
        "sweep.name=parallel", "fusion=pose,late", "fold=0,1", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2"
    )
    assert result.returncode == 0, result.stderr[-3000:]
    check_every_run_and_metric(sweeper, "parallel", 4)


@pytest.mark.slow
def test_optuna_sweep_minimises_the_mean_validation_loss_over_folds(sweeper):
    result = sweeper.run(
        "+sweep=optuna", "sweep.name=optuna", "hydra.sweeper.n_trials=2", "sweep.folds=[0,1]", "fusion=pose"
    )
    assert result.returncode == 0, result.stderr[-3000:]
    client, parent, runs = sweeper.children("optuna")
    assert len(runs) == 4  # 2 trials × 2 folds, each fold its own child run
    trials = {}
    for run in runs:
        key = (run.data.params["optim.other.lr"], run.data.params["model.temporal.hidden"])
        trials.setdefault(key, []).append(run.data.metrics["val/loss"])
    assert len(trials) == 2 and all(len(v) == 2 for v in trials.values())
    results = OmegaConf.load(next((sweeper.root / "sweeps" / "optuna").glob("*/optimization_results.yaml")))
    assert results.best_value == pytest.approx(min(np.mean(v) for v in trials.values()), rel=1e-5)


@pytest.mark.slow
def test_exp2_report_has_the_binary_scores_of_its_runs(sweeper, tmp_path):
    result = sweeper.run("+sweep=exp2", "sweep.name=tiny2", "fusion=pose", "fold=0,1")
    assert result.returncode == 0, result.stderr[-3000:]
    report = sweeper.report("--sweep", "tiny2", "--out", str(tmp_path / "report"), "--no-log")
    assert report.returncode == 0, report.stderr[-3000:]
    _, _, runs = sweeper.children("tiny2")
    assert {r.data.params["head"] for r in runs} == {"binary"} and len(runs) == 2
    table = pd.read_csv(tmp_path / "report" / "exp2.csv").set_index("score")
    for score, key in [("recall", "test/sequence/ADDRESSED/recall"), ("specificity", "test/sequence/specificity")]:
        values = 100 * np.array([r.data.metrics[key] for r in runs])
        assert table.loc[score, "mean"] == pytest.approx(values.mean())
    assert (tmp_path / "report" / "exp2.png").stat().st_size > 10_000
    assert not (tmp_path / "report" / "table2.csv").exists()  # no 3-class runs, no Table II


@pytest.mark.slow
def test_a_job_killed_by_the_scheduler_is_marked_killed_and_redone(sweeper):
    """submitit_local, two jobs at once: one gets SIGTERM then SIGKILL (what SLURM sends at a time limit or
    `scancel`). It is marked KILLED and so is the sweep's parent; the other finishes; a rerun redoes only
    the killed one, and the parent is FINISHED with one finished run per configuration, each with every
    metric and one value per epoch (what a submitit sweep that nobody stops gives: the launcher's test)."""
    overrides = ["sweep.name=scancel", "fusion=late", "fold=0,1", "trainer.max_epochs=4", "callbacks/stopping=none",
                 "hydra/launcher=submitit_local"]  # fmt: skip
    process = subprocess.Popen(sweeper.command(*overrides), env=sweeper.env, cwd=sweeper.root, text=True,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip
    # both jobs have begun training: each run folder's journal has its first step (trainer.log_every_n_steps=1)
    journals = sweeper.root / "sweeps" / "scancel"
    wait_for(lambda: len(list(journals.glob("*/*/metrics.jsonl"))) == 2, 180, "both jobs' metrics.jsonl",
             process=process)  # fmt: skip
    # the job that started last, as a scheduler would stop one: it has only begun, so it is still training
    job = max(child_processes(process, "submitit.local._local", recursive=True), key=lambda p: p.create_time())
    job.send_signal(signal.SIGTERM)
    try:
        job.wait(timeout=3)  # the grace a scheduler gives (SLURM's KillWait) before SIGKILL
    except psutil.TimeoutExpired:
        try:
            job.kill()
        except psutil.NoSuchProcess:
            pass  # it stopped on SIGTERM just then
    _, stderr = process.communicate(timeout=600)
    assert process.returncode != 0  # the sweep says it did not complete
    client, parent, runs = sweeper.children("scancel")
    assert sorted(r.info.status for r in runs) == ["FINISHED", "KILLED"], stderr[-2000:]
    assert parent.info.status == "KILLED"
    rerun = sweeper.run(*overrides)
    assert rerun.returncode == 0, rerun.stderr[-3000:]
    client, parent, runs = sweeper.children("scancel")
    finished = [r for r in runs if r.info.status == "FINISHED"]
    assert parent.info.status == "FINISHED" and len(runs) == 3
    assert sorted(r.data.params["fold"] for r in finished) == ["0", "1"]
    for run in finished:
        assert not [k for k in STABLE_TEST_KEYS if k not in run.data.metrics], run.info.run_name
        for key in ("train/loss", "val/loss"):
            assert len(client.get_metric_history(run.info.run_id, key)) == 4  # trainer.max_epochs=4
