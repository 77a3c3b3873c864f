"""The statistics of the report's comparison of models (`compare.py`): the follow-up paper's protocol score
of one model at one level, and the difference between two models paired by (fold, seed), with a
two-stage bootstrap interval.

Scores are weighted F1 in percent, differences in percentage points ("points").

- **Protocol score** (method §14): for each seed, the mean over folds weighted by fold size (a fold's
  number of test sequences, the run metric `test/sequences`; every fold weighs the same when any run
  compared lacks it, and the report says so); then the mean ± population std of those per-seed means over
  the seeds. With a single seed the ± is the (weighted, population) std over folds instead.
- **Paired difference A − B**: the units are the (fold, seed) pairs that both models ran; a unit that only
  one of them has is left out, counted and named. The estimate is the protocol's mean on the per-unit
  differences; its 95 % interval is the 2.5th–97.5th percentile of the same statistic over a two-stage
  (cluster) bootstrap that resamples the folds with replacement and, independently, the seeds with
  replacement (10,000 resamples from a fixed numpy seed, so the interval is the same on every run).

Pure pandas / numpy.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from addressee.evaluation.keys import level_key

#: Levels compared, and how the comparison names them.
LEVELS: dict[str, str] = {"sequence": "sequences", "utterance": "utterances", "first": "first 0.8 s"}
#: The run metric with a fold's number of test sequences: its weight in the mean over folds.
SEQUENCES_KEY = "test/sequences"
#: Bootstrap resamples per interval, and the numpy seed they are drawn from.
RESAMPLES = 10_000
BOOTSTRAP_SEED = 2025
#: Left-out units named in a statement; the rest are counted.
NAMED_LEFT_OUT = 4

MINUS = "\N{MINUS SIGN}"


@dataclass(frozen=True)
class Weights:
    """Each fold's weight in a mean over folds: its number of test sequences, or equal weights."""

    #: fold → number of test sequences (the mean over the runs of that fold); empty for equal weights
    by_fold: dict[int, float]
    #: runs compared that lack `test/sequences` (any one of them makes the weights equal)
    lacking: int = 0
    #: runs compared
    n_runs: int = 0

    @property
    def weighted(self) -> bool:
        return bool(self.by_fold)

    def of(self, folds: np.ndarray) -> np.ndarray:
        """The weights of `folds`, in their order (all 1.0 when the weights are equal)."""
        if not self.by_fold:
            return np.ones(len(folds))
        return np.array([self.by_fold[int(f)] for f in folds], dtype=float)

    def describe(self) -> str:
        """One sentence saying how folds are weighted, and why."""
        if self.weighted:
            return "Folds are weighted by their number of test sequences (the runs' `test/sequences`)."
        if self.n_runs == 0:
            return "Folds weigh the same (no runs)."
        return (
            f"Folds weigh the same: {self.lacking} of the {self.n_runs} runs compared lack `test/sequences` "
            "(the number of test sequences, logged by newer runs only), so fold sizes are unknown."
        )


def fold_weights(runs: pd.DataFrame) -> Weights:
    """Fold sizes from the runs' `test/sequences` (mean over a fold's runs); equal weights when any run
    lacks it or has a non-positive count."""
    sizes = pd.to_numeric(runs[SEQUENCES_KEY], errors="coerce") if SEQUENCES_KEY in runs else None
    if sizes is None:
        return Weights({}, len(runs), len(runs))
    lacking = int((sizes.isna() | (sizes <= 0)).sum())
    if lacking or not len(runs):
        return Weights({}, lacking, len(runs))
    by_fold = sizes.groupby(runs["fold"].astype(int)).mean()
    return Weights({int(f): float(v) for f, v in by_fold.items()}, 0, len(runs))


@dataclass(frozen=True)
class ProtocolScore:
    """One model's protocol score at one level, in percent."""

    mean: float
    #: population std over the per-seed means (`over` == "seeds"), or over folds with a single seed
    std: float
    over: str
    n_runs: int
    n_folds: int
    n_seeds: int

    def cell(self) -> str:
        return "—" if self.n_runs == 0 else f"{self.mean:.1f} ± {self.std:.1f}"


@dataclass(frozen=True)
class Difference:
    """Model `a` − model `b` at one level, in percentage points, paired by (fold, seed)."""

    a: str
    b: str
    level: str
    #: the protocol mean of the per-unit differences
    estimate: float
    #: the 95 % two-stage bootstrap interval's ends
    low: float
    high: float
    n_folds: int
    n_seeds: int
    n_pairs: int
    n_left_out: int
    #: the left-out units, "fold F seed S: only MODEL"
    left_out: tuple[str, ...] = field(default_factory=tuple)

    def statement(self) -> str:
        """e.g. 'xae − intermediate, sequences: +3.1 points [−0.4, +6.2] (10 folds × 5 seeds)'."""
        name = f"{self.a} {MINUS} {self.b}, {LEVELS.get(self.level, self.level)}"
        left = ""
        if self.n_left_out:
            named = ", ".join(self.left_out[:NAMED_LEFT_OUT])
            more = f" and {self.n_left_out - NAMED_LEFT_OUT} more" if self.n_left_out > NAMED_LEFT_OUT else ""
            left = f"; {counted(self.n_left_out, 'run')} without a pair left out: {named}{more}"
        if self.n_pairs == 0:
            return f"{name}: not compared, no (fold, seed) run by both{left}"
        grid = f"{counted(self.n_folds, 'fold')} × {counted(self.n_seeds, 'seed')}"
        if self.n_pairs < self.n_folds * self.n_seeds:
            grid = f"{self.n_pairs} pairs over {grid}"
        return f"{name}: {signed(self.estimate)} points [{signed(self.low)}, {signed(self.high)}] ({grid}{left})"


def signed(value: float) -> str:
    """'+3.1', '−0.4' (a true minus sign), 'nan' for a missing number."""
    if not np.isfinite(value):
        return "nan"
    return f"{value:+.1f}".replace("-", MINUS)


def counted(n: int, noun: str) -> str:
    """'1 fold', '3 seeds'."""
    return f"{n} {noun}" + ("" if n == 1 else "s")


def units(runs: pd.DataFrame, model: str, key: str) -> pd.Series:
    """The model's value of metric `key` per (fold, seed) unit that has it (a fraction, not percent)."""
    rows = runs[(runs["model"] == model)]
    if key not in rows:
        return pd.Series(dtype=float, index=pd.MultiIndex.from_tuples([], names=["fold", "seed"]))
    values = pd.to_numeric(rows[key], errors="coerce")
    index = pd.MultiIndex.from_arrays([rows["fold"].astype(int), run_seeds(rows)], names=["fold", "seed"])
    return pd.Series(values.to_numpy(), index=index).dropna()


def run_seeds(rows: pd.DataFrame) -> np.ndarray:
    """The runs' seeds; all 0 when the table has no seed column (runs logged without one)."""
    return rows["seed"].astype(int).to_numpy() if "seed" in rows else np.zeros(len(rows), dtype=int)


def unit_matrix(values: pd.Series) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(folds, seeds, matrix): the sorted folds and seeds of the (fold, seed)-indexed `values`, and a
    folds × seeds matrix of them, NaN where a unit is absent."""
    folds = np.array(sorted({int(f) for f, _ in values.index}), dtype=int)
    seeds = np.array(sorted({int(s) for _, s in values.index}), dtype=int)
    matrix = np.full((len(folds), len(seeds)), np.nan)
    rows = {f: i for i, f in enumerate(folds)}
    cols = {s: j for j, s in enumerate(seeds)}
    for (fold, seed), value in values.items():
        matrix[rows[int(fold)], cols[int(seed)]] = value
    return folds, seeds, matrix


def per_seed_means(matrix: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Each seed's (column's) mean over the folds (rows) it has, weighted by `weights`; NaN for none."""
    stat, _ = _per_seed(matrix, weights, np.ones((1, matrix.shape[0])))
    return stat[0]


def _per_seed(matrix: np.ndarray, weights: np.ndarray, fold_counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per resample (rows of `fold_counts`, how often each fold was drawn) and seed: the weighted mean
    over the drawn folds, and whether the seed had any drawn fold."""
    present = ~np.isnan(matrix)
    drawn = fold_counts * weights  # resamples × folds: each fold's total weight in the resample
    total = drawn @ np.where(present, matrix, 0.0)
    weight = drawn @ present.astype(float)
    has = weight > 0
    return np.where(has, total / np.where(has, weight, 1.0), np.nan), has


def protocol_statistic(
    matrix: np.ndarray, weights: np.ndarray, fold_counts: np.ndarray, seed_counts: np.ndarray
) -> np.ndarray:
    """The protocol mean for each resample: per seed the weighted mean over the drawn folds, then the mean
    over the drawn seeds (a seed drawn twice counts twice; one with no drawn fold is left out).

    `matrix`: folds × seeds values (NaN where absent); `weights`: per fold; `fold_counts` (resamples ×
    folds) and `seed_counts` (resamples × seeds): how often each was drawn. All ones: the statistic
    itself. A resample with no value at all gives NaN."""
    per_seed, has = _per_seed(matrix, weights, fold_counts)
    counts = seed_counts * has
    total = (counts * np.where(has, per_seed, 0.0)).sum(axis=1)
    n = counts.sum(axis=1)
    return np.where(n > 0, total / np.where(n > 0, n, 1.0), np.nan)


def protocol_score(values: pd.Series, weights: Weights) -> ProtocolScore:
    """The protocol score (percent) of one model's (fold, seed)-indexed values (fractions)."""
    if values.empty:
        return ProtocolScore(float("nan"), float("nan"), "folds", 0, 0, 0)
    folds, seeds, matrix = unit_matrix(values)
    w = weights.of(folds)
    means = per_seed_means(matrix, w)
    if len(seeds) > 1:
        mean, std, over = float(np.nanmean(means)), float(np.nanstd(means)), "seeds"
    else:
        column = matrix[:, 0]
        present = ~np.isnan(column)
        mean = float(np.average(column[present], weights=w[present]))
        std = float(np.sqrt(np.average((column[present] - mean) ** 2, weights=w[present])))
        over = "folds"
    return ProtocolScore(100 * mean, 100 * std, over, len(values), len(folds), len(seeds))


def _draw_counts(rng: np.random.Generator, resamples: int, n: int) -> np.ndarray:
    """resamples × n: how often each of n items was drawn in n draws with replacement."""
    counts = np.zeros((resamples, n))
    np.add.at(counts, (np.arange(resamples)[:, None], rng.integers(0, n, size=(resamples, n))), 1.0)
    return counts


def paired_difference(
    runs: pd.DataFrame,
    a: str,
    b: str,
    level: str,
    weights: Weights,
    resamples: int = RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> Difference:
    """Model `a` − model `b` at `level` (percentage points), over the (fold, seed) units both ran, with
    its 95 % two-stage bootstrap interval (folds resampled with replacement, then seeds, independently;
    `resamples` draws from numpy seed `seed`)."""
    key = level_key(level)
    ours, theirs = units(runs, a, key), units(runs, b, key)
    both = ours.index.intersection(theirs.index)
    alone = [(unit, a) for unit in ours.index.difference(both)] + [(unit, b) for unit in theirs.index.difference(both)]
    left_out = tuple(f"fold {f} seed {s}: only {m}" for (f, s), m in sorted(alone))
    if not len(both):
        nan = float("nan")
        return Difference(a, b, level, nan, nan, nan, 0, 0, 0, len(left_out), left_out)
    diff = ours.loc[both] - theirs.loc[both]
    folds, seeds, matrix = unit_matrix(diff)
    w = weights.of(folds)
    estimate = float(protocol_statistic(matrix, w, np.ones((1, len(folds))), np.ones((1, len(seeds))))[0])
    rng = np.random.default_rng(seed)
    fold_counts = _draw_counts(rng, resamples, len(folds))
    seed_counts = _draw_counts(rng, resamples, len(seeds))
    stats = protocol_statistic(matrix, w, fold_counts, seed_counts)
    stats = stats[np.isfinite(stats)]
    low, high = (float(v) for v in np.percentile(stats, [2.5, 97.5])) if len(stats) else (float("nan"),) * 2
    return Difference(
        a, b, level, 100 * estimate, 100 * low, 100 * high, len(folds), len(seeds), len(both), len(left_out), left_out
    )
