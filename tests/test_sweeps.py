"""Sweeps end to end: a tiny Exp. 1 sweep through the real `python train.py -m sweep=exp1`, its MLflow
parent and children, resuming, failures, parallel launchers, and `python -m addressee.report` checked
against the child runs' own metrics."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from omegaconf import OmegaConf
from sweeper import Sweeper

from addressee import tracking
from addressee.training import sweeps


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
