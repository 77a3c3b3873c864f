"""Sweeps end to end: a tiny Exp. 1 sweep through the real `python train.py -m sweep=exp1`, its MLflow
parent and children, resuming, failures, parallel launchers, and `python -m addressee.report` checked
against the child runs' own metrics."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import numpy as np
import pandas as pd
import psutil
import pytest
from helpers import FAST, run_train, train_command, wait_for
from mlflow import MlflowClient
from omegaconf import OmegaConf

from addressee import tracking
from addressee.paths import PROJECT_DIR
from addressee.training import sweep_runs, sweeps

STABLE_TEST_KEYS = [
    "test/sequence/f1_weighted",
    "test/utterance/f1_weighted",
    "test/first/f1_weighted",
    *[f"test/incremental/{b}/f1_weighted" for b in ("0.8s", "1.6s", "2.4s", "over2.4s")],
    *[f"test/sequence/{c}/{m}" for c in ("ROBOT", "LEFT", "RIGHT") for m in ("precision", "recall", "f1")],
]


class Sweeper:
    """Runs `python train.py -m sweep=exp1 …` on the tiny corpus against its own MLflow database."""

    def __init__(self, root, data_overrides):
        self.root = root
        self.uri = f"sqlite:///{root}/mlflow.db"
        self.env = {**os.environ, "MLFLOW_TRACKING_URI": self.uri, "ADDRESSEE_OUTPUTS": str(root)}
        self.base = [*data_overrides, *FAST, f"logger.artifact_location={root}/artifacts"]
        self.base += ["trainer.enable_progress_bar=false", "trainer.log_every_n_steps=1"]

    def overrides(self, *overrides: str) -> list[str]:
        sweep = [] if any(o.startswith(("+sweep=", "sweep=")) for o in overrides) else ["sweep=exp1"]
        return [*sweep, *self.base, *overrides]

    def command(self, *overrides: str) -> list[str]:
        return train_command(*self.overrides(*overrides), multirun=True)

    def run(self, *overrides: str) -> subprocess.CompletedProcess:
        return run_train(*self.overrides(*overrides), multirun=True, env=self.env, cwd=self.root, timeout=900)

    def report(self, *args: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            [sys.executable, "-m", "addressee.report", *args],
            capture_output=True,
            text=True,
            env=self.env,
            cwd=PROJECT_DIR,
            timeout=300,
        )

    def children(self, name: str):
        client = MlflowClient(self.uri)
        exp = client.get_experiment_by_name("addressee")
        parent = sweep_runs.find_parent(client, exp.experiment_id, name)
        return client, parent, sweep_runs.children(client, exp.experiment_id, parent.info.run_id)


@pytest.fixture(scope="module")
def tiny_sweep(tmp_path_factory, tiny_data_overrides):
    """2 fusions × 2 folds, one short epoch each, each explained on 4 test sequences."""
    sweeper = Sweeper(tmp_path_factory.mktemp("sweep"), tiny_data_overrides)
    explain = ["evaluation.explain=true", "evaluation.explain_args.steps=2", "evaluation.explain_args.max_sequences=4"]
    result = sweeper.run("sweep.name=tiny", "fusion=pose,late", "fold=0,1", *explain)
    assert result.returncode == 0, result.stderr[-3000:]
    return sweeper, result


@pytest.mark.slow
def test_sweep_has_one_parent_with_a_child_per_fusion_and_fold(tiny_sweep):
    sweeper, result = tiny_sweep
    client, parent, runs = sweeper.children("tiny")
    assert parent.info.status == "FINISHED"
    assert sorted((r.data.params["fusion"], r.data.params["fold"]) for r in runs) == [
        ("late", "0"),
        ("late", "1"),
        ("pose", "0"),
        ("pose", "1"),
    ]
    assert {r.info.status for r in runs} == {"FINISHED"}
    assert all(r.data.tags[tracking.SWEEP_TAG] == "tiny" for r in runs)
    assert len({r.data.tags[tracking.HASH_TAG] for r in runs}) == 4
    expected = OmegaConf.create(parent.data.tags[tracking.EXPECTED_TAG])
    assert len(expected) == 4
    assert "4 runs this time (0 failed)" in result.stdout


@pytest.mark.slow
def test_report_numbers_are_the_child_runs_metrics(tiny_sweep, tmp_path):
    sweeper, _ = tiny_sweep
    result = sweeper.report("--sweep", "tiny", "--out", str(tmp_path / "report"))
    assert result.returncode == 0, result.stderr[-3000:]
    client, parent, runs = sweeper.children("tiny")
    table2 = pd.read_csv(tmp_path / "report" / "table2.csv")
    table3 = pd.read_csv(tmp_path / "report" / "table3.csv")
    buckets = pd.read_csv(tmp_path / "report" / "incremental.csv")
    for fusion in ("pose", "late"):
        mine = [r for r in runs if r.data.params["fusion"] == fusion]
        for level in ("sequence", "utterance", "first"):
            values = 100 * np.array([r.data.metrics[f"test/{level}/f1_weighted"] for r in mine])
            row = table2[(table2["model"] == fusion) & (table2["level"] == level)].iloc[0]
            assert row["mean"] == pytest.approx(values.mean()) and row["std"] == pytest.approx(values.std())
            assert row["folds"] == 2
        values = 100 * np.array([r.data.metrics["test/sequence/LEFT/recall"] for r in mine])
        row = table3[(table3["model"] == fusion) & (table3["class"] == "LEFT") & (table3["metric"] == "recall")]
        assert row["mean"].iloc[0] == pytest.approx(values.mean())
        values = 100 * np.array([r.data.metrics["test/incremental/0.8s/f1_weighted"] for r in mine])
        row = buckets[(buckets["model"] == fusion) & (buckets["bucket"] == "0.8s")]
        assert row["mean"].iloc[0] == pytest.approx(values.mean())
    explained = pd.read_csv(tmp_path / "report" / "explanations.csv")
    for fusion in ("pose", "late"):
        mine = [r for r in runs if r.data.params["fusion"] == fusion]
        for group, key in [("all", "explain/modality/face_share"), ("LEFT", "explain/modality/face_share/LEFT"),
                           ("frame_9", "explain/frames/all/frame_9")]:  # fmt: skip
            values = 100 * np.array([r.data.metrics[key] for r in mine if key in r.data.metrics])
            row = explained[(explained["model"] == fusion) & (explained["group"] == group)].iloc[0]
            assert row["mean"] == pytest.approx(values.mean()) and row["folds"] == len(values) > 0
    assert explained[(explained["model"] == "pose") & (explained["group"] == "all")]["mean"].iloc[0] == 0.0
    markdown = (tmp_path / "report" / "report.md").read_text()
    assert "### Explanations" in markdown
    assert "72.60 ± 6.75" in markdown  # the paper's pose-only Table II entry, beside ours
    assert "⚠ " not in markdown.split("\n", 3)[3]  # below the header line: nothing missing
    for figure in ("table2.png", "per_class.png", "incremental.png", "explanations.png"):
        assert (tmp_path / "report" / figure).stat().st_size > 10_000
    logged = {f.path for f in client.list_artifacts(parent.info.run_id, "report")}
    assert "report/report.md" in logged and "report/table2.png" in logged


def results_table(stdout: str) -> list[str]:
    """The table a named sweep prints at its end (`sweeps.results_table`), as lines."""
    lines = stdout.splitlines()
    start = end = lines.index("test weighted F1 (%), mean ± std over the finished runs:") + 1
    while end < len(lines) and lines[end].startswith("  "):
        end += 1
    return lines[start - 1 : end]


@pytest.mark.slow
def test_rerun_skips_finished_runs(tiny_sweep):
    sweeper, first = tiny_sweep
    result = sweeper.run("sweep.name=tiny", "fusion=pose,late", "fold=0,1")
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout.count("skipped: this config already finished") == 4
    assert "0 runs this time" in result.stdout
    _, _, runs = sweeper.children("tiny")
    assert len(runs) == 4
    table = results_table(result.stdout)
    assert table == results_table(first.stdout)  # the resumed sweep prints the whole sweep's scores again
    assert [line.split()[:3] for line in table[2:]] == [["late", "three_class", "2"], ["pose", "three_class", "2"]]
    mine = [r for r in runs if r.data.params["fusion"] == "pose"]
    values = 100 * np.array([r.data.metrics["test/utterance/f1_weighted"] for r in mine])
    assert f"{values.mean():6.2f} ± {values.std():5.2f}" in table[3]


@pytest.mark.slow
def test_a_failed_run_is_marked_the_others_finish_and_the_report_flags_it(tiny_sweep, tmp_path):
    sweeper, _ = tiny_sweep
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
def test_a_sweep_killed_half_way_reruns_only_what_is_missing(tiny_sweep):
    sweeper, _ = tiny_sweep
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
def test_two_parallel_joblib_jobs_lose_no_run_and_no_metric(tiny_sweep):
    """SQLite under concurrent writers: the parent (and the schema) is created before the workers start,
    and MLflow's SQLite store waits on its lock; this checks that nothing is lost."""
    sweeper, _ = tiny_sweep
    result = sweeper.run(
        "sweep.name=parallel", "fusion=pose,late", "fold=0,1", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2"
    )
    assert result.returncode == 0, result.stderr[-3000:]
    check_every_run_and_metric(sweeper, "parallel", 4)


@pytest.mark.slow
def test_submitit_local_launcher(tiny_sweep):
    sweeper, _ = tiny_sweep
    result = sweeper.run("sweep.name=submitit", "fusion=pose", "fold=0,1", "hydra/launcher=submitit_local")
    assert result.returncode == 0, result.stderr[-3000:]
    check_every_run_and_metric(sweeper, "submitit", 2)


def test_expand_sweep_follows_hydra_precedence():
    params = {"fusion": "intermediate,late,face,pose", "fold": "range(10)"}
    assert len(sweeps.expand_sweep(params, [])) == 40
    assert sweeps.expand_sweep(params, ["fusion=pose", "fold=0,1", "seed=3"]) == [
        {"fusion": "pose", "fold": "0"},
        {"fusion": "pose", "fold": "1"},
    ]


def test_config_hash_ignores_where_a_run_goes_not_what_it_computes():
    base = OmegaConf.create({"fold": 0, "seed": 0, "output_dir": "a", "logger": {"tracking_uri": "x"}, "sweep": {}})
    moved = OmegaConf.merge(base, {"output_dir": "b", "logger": {"tracking_uri": "y"}, "sweep": {"name": "s"}})
    other = OmegaConf.merge(base, {"fold": 1})
    assert sweeps.config_hash(base) == sweeps.config_hash(moved) != sweeps.config_hash(other)
    # logging the model or not changes nothing computed: a sweep begun before the option resumes
    checkpoint = OmegaConf.merge(base, {"checkpoint": {"save": True}})
    logged = OmegaConf.merge(checkpoint, {"checkpoint": {"log_model": "auto"}})
    unsaved = OmegaConf.merge(checkpoint, {"checkpoint": {"save": False}})
    assert sweeps.config_hash(checkpoint) == sweeps.config_hash(logged) != sweeps.config_hash(unsaved)


@pytest.mark.parametrize(
    "name, fusion, head, swept",
    [
        ("exp1", "intermediate", "three_class", {"fusion": "intermediate,late,face,pose", "fold": "range(10)"}),
        ("exp2", "intermediate", "binary", {"fold": "range(10)"}),
        (
            "ablation_pose_repeat",
            "intermediate",
            "three_class",
            {"model.merge.pose_repeat": "1,29", "fold": "range(10)"},
        ),
    ],
)
def test_each_sweep_file_composes_to_its_experiment(name, fusion, head, swept):
    from hydra import compose, initialize_config_dir

    from addressee.paths import CONF_DIR

    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=[f"sweep={name}"], return_hydra_config=True)
    assert (cfg.sweep.name, cfg.fusion.name, cfg.head.name) == (name, fusion, head)
    assert dict(cfg.hydra.sweeper.params) == swept


@pytest.mark.slow
def test_optuna_sweep_minimises_the_mean_validation_loss_over_folds(tiny_sweep):
    sweeper, _ = tiny_sweep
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


def test_report_says_which_settings_differ_between_models():
    from addressee.report.__main__ import settings_table
    from addressee.report.collect import SweepRuns

    params = [
        {"fold": "0", "fusion": "face", "trainer.max_epochs": "4", "seed": "0", "model.temporal.hidden": "512"},
        {"fold": "1", "fusion": "face", "trainer.max_epochs": "4", "seed": "0", "model.temporal.hidden": "512"},
        {"fold": "0", "fusion": "pose", "trainer.max_epochs": "50", "seed": "0", "model.temporal.hidden": "256"},
    ]
    runs = pd.DataFrame({"params": params, "model": ["face", "face", "pose"], "fold": [0, 1, 0]})
    sweep = SweepRuns("s", "p", ["fusion"], runs, pd.DataFrame(columns=["combination", "model", "fold", "status"]), 3)
    assert settings_table(sweep)[2:6] == [
        "| model | trainer.max_epochs |",
        "|---|---|",
        "| face | 4 |",
        "| pose | 50 |",
    ]


@pytest.mark.slow
def test_exp2_report_has_the_binary_scores_of_its_runs(tiny_sweep, tmp_path):
    sweeper, _ = tiny_sweep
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


def submitit_jobs(sweep: subprocess.Popen) -> list[psutil.Process]:
    """The submitit_local job processes a sweep started (`python -m submitit.local._local FOLDER`)."""
    found = []
    for child in psutil.Process(sweep.pid).children(recursive=True):
        try:
            if "submitit.local._local" in child.cmdline():
                found.append(child)
        except psutil.NoSuchProcess:  # a job that ended since the listing
            continue
    return found


@pytest.mark.slow
def test_a_job_killed_by_the_scheduler_is_marked_killed_and_redone(tiny_sweep):
    """submitit_local, two jobs at once: one gets SIGTERM then SIGKILL (what SLURM sends at a time limit or
    `scancel`). It is marked KILLED and so is the sweep's parent; the other finishes; a rerun redoes only
    the killed one, and the parent is FINISHED with one finished run per configuration."""
    sweeper, _ = tiny_sweep
    overrides = ["sweep.name=scancel", "fusion=late", "fold=0,1", "input.image_size=48", "trainer.max_epochs=60",
                 "callbacks/stopping=none", "hydra/launcher=submitit_local"]  # fmt: skip
    process = subprocess.Popen(sweeper.command(*overrides), env=sweeper.env, cwd=sweeper.root, text=True,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip
    # both jobs have begun training: each run folder's journal has its first step (trainer.log_every_n_steps=1)
    journals = sweeper.root / "sweeps" / "scancel"
    wait_for(lambda: len(list(journals.glob("*/*/metrics.jsonl"))) == 2, 180, "both jobs' metrics.jsonl",
             process=process)  # fmt: skip
    job = min(submitit_jobs(process), key=lambda p: p.pid)  # one of the two jobs, as a scheduler would stop it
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
