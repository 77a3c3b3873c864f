"""Models compared on the same folds and seeds: which pairs of a sweep's models are compared (the same
head, at least `MIN_SHARED` shared (fold, seed) units), their protocol scores and paired differences per
level (computed in `protocol_stats.py`), the CSV tables and the report's Markdown section.

`figures.forest` draws the differences, `__main__.sweep_section` writes the section.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import pandas as pd

from addressee.evaluation.keys import level_key
from addressee.report.protocol_stats import (
    BOOTSTRAP_SEED,
    LEVELS,
    RESAMPLES,
    Difference,
    ProtocolScore,
    Weights,
    counted,
    fold_weights,
    paired_difference,
    protocol_score,
    run_seeds,
    units,
)

#: (fold, seed) units two models must share for the report to compare them.
MIN_SHARED = 2


def _head(runs: pd.DataFrame, model: str) -> object:
    rows = runs[runs["model"] == model]
    return rows["head"].iloc[0] if "head" in rows and len(rows) else None


def shared_units(runs: pd.DataFrame, a: str, b: str) -> int:
    """How many (fold, seed) units both models have a run for."""

    def keys(model: str) -> set[tuple[int, int]]:
        rows = runs[runs["model"] == model]
        return set(zip(rows["fold"].astype(int), run_seeds(rows), strict=True))

    return len(keys(a) & keys(b))


def pairs(runs: pd.DataFrame, models: list[str]) -> list[tuple[str, str]]:
    """Every pair (later, earlier) of `models` in their order with the same head: the later model minus
    the earlier one is compared (weighted F1 of a 3-class and a binary head are not comparable)."""
    present = [m for m in models if (runs["model"] == m).any()]
    return [
        (later, earlier)
        for i, earlier in enumerate(present)
        for later in present[i + 1 :]
        if _head(runs, later) == _head(runs, earlier)
    ]


def comparable(runs: pd.DataFrame, models: list[str]) -> bool:
    """Whether two of the models share at least `MIN_SHARED` (fold, seed) units: the report compares
    them then."""
    return any(shared_units(runs, a, b) >= MIN_SHARED for a, b in pairs(runs, models))


@dataclass(frozen=True)
class Comparison:
    """A sweep's models compared: their protocol scores and every pair's differences."""

    models: list[str]
    #: (model, level) → protocol score
    scores: dict[tuple[str, str], ProtocolScore]
    #: model → runs used
    n_runs: dict[str, int]
    differences: list[Difference]
    weights: Weights
    #: folds and seeds of any model compared: the grid a complete sweep fills
    n_folds: int
    n_seeds: int
    #: model pairs not compared because their heads differ
    skipped: list[tuple[str, str]] = field(default_factory=list)

    def models_frame(self) -> pd.DataFrame:
        """compare_models.csv: one row per model and level, in percent."""
        rows = [
            {
                "model": model,
                "level": level,
                "mean": s.mean,
                "std": s.std,
                "std_over": s.over,
                "runs": s.n_runs,
                "folds": s.n_folds,
                "seeds": s.n_seeds,
                "fold_weights": "test sequences" if self.weights.weighted else "equal",
            }
            for (model, level), s in self.scores.items()
        ]
        columns = ["model", "level", "mean", "std", "std_over", "runs", "folds", "seeds", "fold_weights"]
        return pd.DataFrame(rows, columns=columns)

    def differences_frame(self) -> pd.DataFrame:
        """compare_differences.csv: one row per pair and level, in percentage points."""
        rows = [
            {
                "a": d.a,
                "b": d.b,
                "level": d.level,
                "estimate": d.estimate,
                "low": d.low,
                "high": d.high,
                "n_folds": d.n_folds,
                "n_seeds": d.n_seeds,
                "n_pairs": d.n_pairs,
                "n_left_out": d.n_left_out,
                "left_out": "; ".join(d.left_out),
                "fold_weights": "test sequences" if self.weights.weighted else "equal",
            }
            for d in self.differences
        ]
        columns = ["a", "b", "level", "estimate", "low", "high", "n_folds", "n_seeds", "n_pairs", "n_left_out"]
        return pd.DataFrame(rows, columns=[*columns, "left_out", "fold_weights"])

    def statements(self) -> list[str]:
        """One sentence per pair and level (see `Difference.statement`)."""
        return [d.statement() for d in self.differences]


def compare(
    runs: pd.DataFrame, models: list[str], resamples: int = RESAMPLES, seed: int = BOOTSTRAP_SEED
) -> Comparison:
    """The protocol score of each of `models` (in that order) per level, and the paired difference of every
    same-head pair, later − earlier. Fold weights come from all the runs of the models compared."""
    present = [m for m in models if (runs["model"] == m).any()]
    used = runs[runs["model"].isin(present)]
    weights = fold_weights(used)
    scores = {
        (m, level): protocol_score(units(used, m, level_key(level)), weights) for m in present for level in LEVELS
    }
    compared = pairs(used, present)
    differences = [
        paired_difference(used, a, b, level, weights, resamples, seed) for a, b in compared for level in LEVELS
    ]
    every = [(later, earlier) for i, earlier in enumerate(present) for later in present[i + 1 :]]
    return Comparison(
        present,
        scores,
        {m: int((used["model"] == m).sum()) for m in present},
        differences,
        weights,
        int(used["fold"].nunique()),
        len(set(run_seeds(used))),
        [p for p in every if p not in compared],
    )


def runs_cell(comparison: Comparison, model: str) -> str:
    """'50', or '⚠ 48 of 50' when the model lacks some of the sweep's (fold, seed) grid."""
    n = comparison.n_runs[model]
    grid = comparison.n_folds * comparison.n_seeds
    return str(n) if n >= grid else f"⚠ {n} of {grid}"


def markdown(comparison: Comparison, figure: str | None, synthetic: bool) -> list[str]:
    """The section's Markdown: the table of protocol scores, the statements, the figure."""
    levels = " | ".join(LEVELS.values())
    lines = [
        "### Models compared on the same folds and seeds",
        "",
        "Weighted F1 (%) by the follow-up paper's protocol (method §14): for each seed, the mean over folds "
        "weighted by fold size, then the mean ± population std of those means over the seeds; with a single "
        f"seed, ± is the std over folds instead (last column). {comparison.weights.describe()}",
        "",
        f"| model | n runs | {levels} | ± is the std over |",
        "|---|---|" + "---|" * len(LEVELS) + "---|",
    ]
    for model in comparison.models:
        scores = [comparison.scores[(model, level)] for level in LEVELS]
        first = scores[0]
        over = counted(first.n_seeds, "seed") if first.over == "seeds" else f"{counted(first.n_folds, 'fold')} (1 seed)"
        cells = " | ".join(s.cell() for s in scores)
        lines.append(f"| {model} | {runs_cell(comparison, model)} | {cells} | {over} |")
    lines += [
        "",
        "Differences, later model − earlier model, in percentage points, paired by (fold, seed): the same "
        "statistic on each unit's difference, and its 95 % interval from a two-stage bootstrap (folds "
        f"resampled with replacement, and seeds with replacement; {RESAMPLES:,} resamples, numpy seed "
        f"{BOOTSTRAP_SEED}). Runs without a counterpart in the other model are left out and named.",
        "",
    ]
    lines += [f"- {s}" for s in comparison.statements()]
    if comparison.skipped:
        named = ", ".join(f"{a} − {b}" for a, b in comparison.skipped)
        lines += [f"- not compared (different heads): {named}"]
    lines += [""]
    if figure:
        lines += [f"![differences]({figure})", ""]
    if synthetic:
        lines += [
            "On the synthetic corpus these differences and intervals test the code (whether it scores and "
            "ranks the models consistently on what the generator puts in); they are no evidence about how "
            "the models do on people.",
            "",
        ]
    return lines
