"""The report's comparison of models on the same folds and seeds (`addressee/report/compare.py`, its
statistics in `protocol_stats.py`): the protocol score and the paired bootstrap difference on hand-made
tables with known answers, and `python -m addressee.report` on a small fake sweep logged to a SQLite
MLflow store, its interval recomputed resample by resample."""

from __future__ import annotations

import re

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest
from helpers import new_store
from mlflow import MlflowClient
from mlflow.entities import Metric, Param

from addressee import tracking
from addressee.report import compare, protocol_stats
from addressee.report.__main__ import main, sweep_section
from addressee.report.collect import SweepRuns, load_sweep
from addressee.training import sweep_runs

SEQ, UTT, FIRST = "test/sequence/f1_weighted", "test/utterance/f1_weighted", "test/first/f1_weighted"


def grid(model: str, values: dict[tuple[int, int], float], sizes: dict[int, float] | None = None) -> pd.DataFrame:
    """One model's runs: (fold, seed) → the sequence-level score (the other levels the same)."""
    rows = []
    for (fold, seed), value in values.items():
        row = {"model": model, "fold": fold, "seed": seed, "head": "three_class", SEQ: value, UTT: value, FIRST: value}
        if sizes is not None:
            row[protocol_stats.SEQUENCES_KEY] = sizes[fold]
        rows.append(row)
    return pd.DataFrame(rows)


def full(f: int, s: int, value) -> dict[tuple[int, int], float]:
    return {(fold, seed): value(fold, seed) for fold in range(f) for seed in range(s)}


def test_a_constant_difference_is_its_own_estimate_and_interval():
    rng = np.random.default_rng(1)
    base = full(4, 3, lambda f, s: 0.5 + 0.3 * rng.random())
    runs = pd.concat([grid("A", base), grid("B", {k: v + 0.05 for k, v in base.items()})])
    d = protocol_stats.paired_difference(runs, "B", "A", "sequence", protocol_stats.fold_weights(runs))
    assert d.estimate == pytest.approx(5.0) and d.low == pytest.approx(5.0) and d.high == pytest.approx(5.0)
    assert (d.n_folds, d.n_seeds, d.n_pairs, d.n_left_out) == (4, 3, 12, 0)
    assert d.statement() == "B − A, sequences: +5.0 points [+5.0, +5.0] (4 folds × 3 seeds)"
    reverse = protocol_stats.paired_difference(runs, "A", "B", "first", protocol_stats.fold_weights(runs))
    assert reverse.statement() == "A − B, first 0.8 s: −5.0 points [−5.0, −5.0] (4 folds × 3 seeds)"


def test_fold_sizes_weight_the_mean_over_folds_within_each_seed():
    values = {(0, 0): 0.6, (0, 1): 0.7, (1, 0): 0.8, (1, 1): 0.9}
    weighted = grid("A", values, sizes={0: 100, 1: 300})
    score = protocol_stats.protocol_score(
        protocol_stats.units(weighted, "A", SEQ), protocol_stats.fold_weights(weighted)
    )
    # seed 0: (100·0.6 + 300·0.8) / 400 = 0.75; seed 1: (100·0.7 + 300·0.9) / 400 = 0.85
    assert (score.mean, score.std, score.over) == (pytest.approx(80.0), pytest.approx(5.0), "seeds")
    assert (score.n_runs, score.n_folds, score.n_seeds) == (4, 2, 2)
    equal = grid("A", values)  # no test/sequences: folds weigh the same
    weights = protocol_stats.fold_weights(equal)
    score = protocol_stats.protocol_score(protocol_stats.units(equal, "A", SEQ), weights)
    assert (score.mean, score.std) == (pytest.approx(75.0), pytest.approx(5.0))  # seeds: 0.7 and 0.8
    assert not weights.weighted and "4 of the 4 runs compared lack `test/sequences`" in weights.describe()
    one_lacks = weighted.copy()
    one_lacks.loc[0, protocol_stats.SEQUENCES_KEY] = np.nan
    assert not protocol_stats.fold_weights(one_lacks).weighted


def test_with_one_seed_the_std_is_over_folds():
    runs = grid("A", {(0, 0): 0.6, (1, 0): 0.8}, sizes={0: 100, 1: 300})
    score = protocol_stats.protocol_score(protocol_stats.units(runs, "A", SEQ), protocol_stats.fold_weights(runs))
    # mean (100·0.6 + 300·0.8) / 400 = 0.75; std √((100·0.15² + 300·0.05²) / 400) = √0.0075
    assert (score.mean, score.std, score.over) == (pytest.approx(75.0), pytest.approx(100 * 0.0075**0.5), "folds")


def test_a_unit_without_a_pair_is_left_out_and_counted():
    a = full(3, 2, lambda f, s: 0.5)
    b = {k: 0.5 + 0.01 * (k[0] + 1) + 0.1 * k[1] for k in a if k != (1, 1)}
    runs = pd.concat([grid("a", a), grid("b", b)])
    d = protocol_stats.paired_difference(runs, "b", "a", "sequence", protocol_stats.fold_weights(runs))
    # seed 0: folds 0–2 → 0.01, 0.02, 0.03 (mean 0.02); seed 1: folds 0 and 2 → 0.11, 0.13 (mean 0.12)
    assert d.estimate == pytest.approx(7.0)
    assert (d.n_folds, d.n_seeds, d.n_pairs, d.n_left_out) == (3, 2, 5, 1)
    assert d.left_out == ("fold 1 seed 1: only a",)
    assert d.statement().endswith(
        "(5 pairs over 3 folds × 2 seeds; 1 run without a pair left out: fold 1 seed 1: only a)"
    )
    alone = protocol_stats.paired_difference(grid("a", {(0, 0): 0.5}), "a", "b", "sequence", protocol_stats.Weights({}))
    assert alone.n_pairs == 0 and alone.n_left_out == 1 and "not compared" in alone.statement()


def noisy_pair(shift: float, noise: float, seed: int = 3) -> pd.DataFrame:
    """A on 10 folds × 5 seeds with fold and seed effects; B = A + shift + per-unit noise."""
    rng = np.random.default_rng(seed)
    fold_effect, seed_effect = rng.normal(0, 0.05, 10), rng.normal(0, 0.01, 5)
    a = full(10, 5, lambda f, s: 0.6 + fold_effect[f] + seed_effect[s] + rng.normal(0, 0.02))
    b = {k: v + shift + rng.normal(0, noise) for k, v in a.items()}
    sizes = {f: 80.0 + 10 * f for f in range(10)}
    return pd.concat([grid("A", a, sizes), grid("B", b, sizes)])


def test_the_bootstrap_is_deterministic_and_its_seed_matters():
    runs = noisy_pair(0.03, 0.02)
    weights = protocol_stats.fold_weights(runs)
    first = protocol_stats.paired_difference(runs, "B", "A", "sequence", weights)
    again = protocol_stats.paired_difference(runs, "B", "A", "sequence", weights)
    other = protocol_stats.paired_difference(
        runs, "B", "A", "sequence", weights, seed=protocol_stats.BOOTSTRAP_SEED + 1
    )
    assert (first.estimate, first.low, first.high) == (again.estimate, again.low, again.high)
    assert other.estimate == first.estimate and (other.low, other.high) != (first.low, first.high)
    assert first.low < first.estimate < first.high


def test_the_interval_covers_a_known_noisy_difference():
    runs = noisy_pair(0.03, 0.02)
    d = protocol_stats.paired_difference(runs, "B", "A", "sequence", protocol_stats.fold_weights(runs))
    assert d.low < 3.0 < d.high and d.low > 0  # the true shift is 3 points; 50 pairs make it clear of 0
    assert 0.3 < d.high - d.low < 4.0
    flat = protocol_stats.paired_difference(
        noisy_pair(0.0, 0.02), "B", "A", "sequence", protocol_stats.fold_weights(runs)
    )
    assert flat.low < 0 < flat.high


def test_the_protocol_statistic_of_a_resample_counts_repeated_folds_and_seeds():
    matrix = np.array([[0.1, 0.2], [0.3, np.nan]])  # fold 1 has no seed-1 unit
    weights = np.array([1.0, 3.0])
    fold_counts = np.array([[1.0, 1.0], [2.0, 0.0], [0.0, 2.0]])
    seed_counts = np.array([[1.0, 1.0], [0.0, 2.0], [0.0, 2.0]])
    stats = protocol_stats.protocol_statistic(matrix, weights, fold_counts, seed_counts)
    # the full data: seed 0 (0.1 + 3·0.3) / 4 = 0.25, seed 1 0.2 → 0.225; fold 0 twice, seed 1 twice → 0.2;
    # fold 1 twice, seed 1 twice: no value at all → NaN
    assert stats[:2] == pytest.approx([0.225, 0.2]) and np.isnan(stats[2])


def test_models_compare_only_with_two_shared_units_and_the_same_head():
    a = grid("a", {(0, 0): 0.5, (1, 0): 0.6})
    assert compare.comparable(pd.concat([a, grid("b", {(0, 0): 0.5, (1, 0): 0.7})]), ["a", "b"])
    assert not compare.comparable(pd.concat([a, grid("b", {(0, 0): 0.5, (2, 0): 0.7})]), ["a", "b"])
    binary = grid("b", {(0, 0): 0.5, (1, 0): 0.7}).assign(head="binary")
    assert not compare.comparable(pd.concat([a, binary]), ["a", "b"])


def hand_made_sweep(runs: pd.DataFrame) -> SweepRuns:
    """A SweepRuns as `load_sweep` makes it, from a table of runs (model, fold, seed, metrics)."""
    runs = runs.assign(
        run_id=[f"r{i}" for i in range(len(runs))],
        status="FINISHED",
        start=range(len(runs)),
        fusion=runs["model"],
        params=[
            {"fold": str(f), "seed": str(s), "data": "synthetic"}
            for f, s in zip(runs["fold"], runs["seed"], strict=True)
        ],
    ).reset_index(drop=True)
    return SweepRuns(
        "hand",
        "p",
        ["fusion"],
        runs,
        pd.DataFrame(columns=["combination", "model", "fold", "seed", "status"]),
        len(runs),
    )


def test_sweep_section_compares_models_and_averages_seeds_within_folds(tmp_path):
    sizes = {0: 100.0, 1: 200.0, 2: 100.0}
    a = grid("a", full(3, 2, lambda f, s: 0.5 + 0.1 * f + 0.02 * s), sizes)
    b = grid("b", full(3, 2, lambda f, s: 0.56 + 0.1 * f + 0.02 * s), sizes)
    lines = sweep_section(hand_made_sweep(pd.concat([a, b])), tmp_path, "")
    text = "\n".join(lines)
    assert "### Models compared on the same folds and seeds" in text
    assert "- b − a, sequences: +6.0 points [+6.0, +6.0] (3 folds × 2 seeds)" in lines
    # protocol: per seed (100·0.5 + 200·0.6 + 100·0.7) / 400 = 0.6 (+0.02 for seed 1) → 61.0 ± 1.0 over seeds
    assert "| a | 6 | 61.0 ± 1.0 | 61.0 ± 1.0 | 61.0 ± 1.0 | 2 seeds |" in text
    # Table II and every fold: a fold is the mean of its seeds (51, 61, 71), ± over those three folds
    assert "| a | 3 (6 runs) | 61.0 ± 8.2 | 61.0 ± 8.2 | 61.0 ± 8.2 | — | — | — |" in text
    assert "| a | 51.0 | 61.0 | 71.0 |" in text
    assert "they are no evidence about how the models do on people" in text
    for name in ("compare_models.csv", "compare_differences.csv", "compare_differences.png", "table2.csv"):
        assert (tmp_path / name).is_file()
    apart = pd.concat([a[a["fold"] == 0], b[b["fold"] > 0]])  # no (fold, seed) unit in common
    (tmp_path / "apart").mkdir()
    lines = sweep_section(hand_made_sweep(apart), tmp_path / "apart", "")
    assert "### Models compared on the same folds and seeds" not in lines


# ---------------------------------------------------------------- end to end, through MLflow and the CLI

MODELS = {"paper2023": "intermediate", "iae": "iae", "xae": "xae"}  # model param → fusion param
SIZES = {0: 120.0, 1: 80.0, 2: 100.0}
SKIPPED = ("iae", 2, 1)  # expected, never run


def score(model: str, fold: int, seed: int) -> float:
    """The fake runs' sequence weighted F1: xae is the 2023 model + 0.05 on every unit, iae noisy."""
    base = 0.55 + 0.04 * fold + 0.01 * seed
    return {"paper2023": base, "xae": base + 0.05, "iae": base + 0.02 * np.sin(7 * fold + 3 * seed)}[model]


def log_fake_sweep(uri: str, name: str, artifacts: str) -> None:
    """A parent and its children as `python train.py -m sweep=compare` logs them (tags, params, metrics),
    3 models × 3 folds × 2 seeds, one of them never run."""
    exp_id = tracking.prepare_store(uri, "addressee", artifacts)
    client = MlflowClient(uri)
    expected = [{"model": m, "seed": str(s), "fold": str(f)} for m in MODELS for s in range(2) for f in range(3)]
    parent = sweep_runs.create_parent(client, exp_id, name, expected)
    start = 1_700_000_000_000
    for i, combination in enumerate(expected):
        model, fold, seed = combination["model"], int(combination["fold"]), int(combination["seed"])
        if (model, fold, seed) == SKIPPED:
            continue
        tags = sweep_runs.child_tags(parent, name, f"hash{i}")
        run = client.create_run(exp_id, start_time=start + 1000 * i, tags=tags)
        params = {"model": model, "fusion": MODELS[model], "head": "three_class", "fold": fold, "seed": seed}
        params |= {"data": "synthetic", "trainer.max_epochs": 8}
        value = score(model, fold, seed)
        metrics = {SEQ: value, UTT: value + 0.01, FIRST: value - 0.02, protocol_stats.SEQUENCES_KEY: SIZES[fold]}
        metrics |= {f"test/sequence/{c}/f1": value for c in ("ROBOT", "LEFT", "RIGHT")}
        metrics |= {f"test/incremental/{b}/f1_weighted": value for b in ("0.8s", "1.6s", "2.4s", "over2.4s")}
        client.log_batch(
            run.info.run_id,
            metrics=[Metric(k, float(v), start + 1000 * i, 0) for k, v in metrics.items()],
            params=[Param(k, str(v)) for k, v in params.items()],
        )
        client.set_terminated(run.info.run_id, "FINISHED", end_time=start + 1000 * i + 500)
    client.set_terminated(parent, "FINISHED")


COMPARED = [("iae", "intermediate"), ("xae", "intermediate"), ("xae", "iae")]  # later − earlier, same head


def bootstrap_by_hand(
    diff: dict[tuple[int, int], float], sizes: dict[int, float], resamples: int, seed: int
) -> tuple[float, float]:
    """The 95 % two-stage bootstrap interval (points) of the per-unit differences `diff`, by its
    definition one resample at a time: the folds drawn with replacement, then the seeds (numpy's
    generator from `seed`, folds first); per drawn seed the size-weighted mean over the drawn folds it
    has, each draw counted; the mean over the drawn seeds that have any."""
    folds, seeds = sorted({f for f, _ in diff}), sorted({s for _, s in diff})
    rng = np.random.default_rng(seed)
    fold_draws = rng.integers(0, len(folds), size=(resamples, len(folds)))
    seed_draws = rng.integers(0, len(seeds), size=(resamples, len(seeds)))
    stats = []
    for drawn_folds, drawn_seeds in zip(fold_draws, seed_draws, strict=True):
        means = []
        for j in drawn_seeds:
            found = [(folds[i], seeds[j]) for i in drawn_folds if (folds[i], seeds[j]) in diff]
            if found:
                means.append(sum(sizes[f] * diff[(f, s)] for f, s in found) / sum(sizes[f] for f, _ in found))
        if means:
            stats.append(sum(means) / len(means))
    low, high = np.percentile(stats, [2.5, 97.5])
    return 100 * float(low), 100 * float(high)


@pytest.mark.slow  # a new MLflow store and the report's figures: about 8 s on the 2-core CPU
def test_report_compares_the_models_of_a_sweep_on_shared_folds_and_seeds(tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    uri = new_store(tmp_path / "mlflow.db")
    log_fake_sweep(uri, "fake-compare", str(tmp_path / "artifacts"))
    out = tmp_path / "report"
    main(["--sweep", "fake-compare", "--tracking-uri", uri, "--out", str(out), "--no-log"])
    printed = capsys.readouterr().out

    sweep = load_sweep(MlflowClient(uri), "addressee", "fake-compare", ["fusion", "head"])
    assert sweep.models() == ["intermediate", "iae", "xae"] and len(sweep.runs) == 17
    assert sorted(set(sweep.runs["seed"])) == [0, 1]
    expected = compare.compare(sweep.runs, sweep.models())
    statements = expected.statements()
    assert len(statements) == 9  # 3 pairs × 3 levels
    assert "xae − intermediate, sequences: +5.0 points [+5.0, +5.0] (3 folds × 2 seeds)" in statements
    left_out = "5 pairs over 3 folds × 2 seeds; 1 run without a pair left out: fold 2 seed 1: only xae"
    assert "xae − iae, sequences: " in printed and left_out in printed
    lines = printed.splitlines()
    summary = next(i for i, line in enumerate(lines) if line.startswith("sweep fake-compare: 17 runs over 3 models"))
    assert "synthetic corpus: these numbers test the code, not how the models do on people" in lines[summary + 1]
    assert [line.strip() for line in lines[summary + 2 : summary + 11]] == statements

    markdown = (out / "report.md").read_text()
    assert "### Models compared on the same folds and seeds" in markdown
    assert all(f"- {s}" in markdown for s in statements)
    assert "they are no evidence about how the models do on people" in markdown
    assert "| iae | ⚠ 5 of 6 |" in markdown  # the model with a run missing, in the comparison's table
    assert "⚠ 3 (5 of 6 runs; fold 2 seed 1: missing)" in markdown  # and in Table II's folds column
    differences = pd.read_csv(out / "compare_differences.csv")
    compared = [(a, b, level) for a, b in COMPARED for level in ("sequence", "utterance", "first")]
    assert list(zip(differences["a"], differences["b"], differences["level"], strict=True)) == compared
    # the forest plot: 7 in wide, 0.32 in per difference + 1.2 in tall, at 130 dpi — one row per difference
    assert plt.imread(out / "compare_differences.png").shape[:2] == (round((0.32 * 9 + 1.2) * 130), 7 * 130)

    # the CSVs and the printed numbers are compare.py's, and the protocol's mean and interval are computed
    # by hand
    row = differences[(differences["a"] == "iae") & (differences["b"] == "intermediate")]
    row = row[row["level"] == "sequence"].iloc[0]
    ours = next(d for d in expected.differences if (d.a, d.b, d.level) == ("iae", "intermediate", "sequence"))
    assert (row["estimate"], row["low"], row["high"]) == pytest.approx((ours.estimate, ours.low, ours.high))
    shown = re.search(r"iae − intermediate, sequences: (\S+) points \[(\S+), (\S+)\]", printed)
    assert shown is not None
    numbers = [float(g.replace("−", "-")) for g in shown.groups()]
    assert numbers == pytest.approx([ours.estimate, ours.low, ours.high], abs=0.05)
    units = [(f, s) for f in range(3) for s in range(2) if (f, s) != (2, 1)]
    per_seed = []
    for seed in (0, 1):
        mine = [(f, score("iae", f, s) - score("paper2023", f, s)) for f, s in units if s == seed]
        per_seed.append(sum(SIZES[f] * d for f, d in mine) / sum(SIZES[f] for f, _ in mine))
    assert ours.estimate == pytest.approx(100 * np.mean(per_seed))
    by_unit = {(f, s): score("iae", f, s) - score("paper2023", f, s) for f, s in units}
    low, high = bootstrap_by_hand(by_unit, SIZES, protocol_stats.RESAMPLES, protocol_stats.BOOTSTRAP_SEED)
    assert (ours.low, ours.high) == pytest.approx((low, high), abs=1e-9)
    assert (round(low, 1), round(high, 1)) == (-1.1, 2.0)  # the interval docs/sweeps.md shows
    models = pd.read_csv(out / "compare_models.csv").set_index(["model", "level"])
    for seed_means in [[sum(SIZES[f] * score("paper2023", f, s) for f in range(3)) / 300 for s in (0, 1)]]:
        assert models.loc[("intermediate", "sequence"), "mean"] == pytest.approx(100 * np.mean(seed_means))
        assert models.loc[("intermediate", "sequence"), "std"] == pytest.approx(100 * np.std(seed_means))
    assert set(models["std_over"]) == {"seeds"} and set(models["fold_weights"]) == {"test sequences"}

    # the paper's tables average a fold's seeds first: mean ± std over folds, not over runs
    table2 = pd.read_csv(out / "table2.csv").set_index(["model", "level"])
    fold_means = [np.mean([score("paper2023", f, s) for s in (0, 1)]) for f in range(3)]
    assert table2.loc[("intermediate", "sequence"), "mean"] == pytest.approx(100 * np.mean(fold_means))
    assert table2.loc[("intermediate", "sequence"), "std"] == pytest.approx(100 * np.std(fold_means))
    assert table2.loc[("intermediate", "sequence"), "folds"] == 3
    assert f"| intermediate | {100 * fold_means[0]:.1f} | {100 * fold_means[1]:.1f} |" in markdown  # every fold
    assert "| iae | " in markdown and "⚠ 1 of 2 seeds" in markdown  # fold 2 of iae has one of its two seeds
    assert "Settings that differ" not in markdown  # seeds 0 and 1 for every model: not a difference
