"""The paper's tables from a sweep's runs, in percent, mean ± std over folds, the paper's numbers beside.

std is the population standard deviation over folds (numpy's default, ddof=0). A model with a missing
or failed fold is averaged over the folds it has and flagged ⚠ with the folds that are not there. When a
model has several seeds per fold, a fold's score is first the mean over its seeds, so that every "over
folds" statistic here is over folds, not over runs (the protocol's mean ± std over seeds: `compare.py`).
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pandas as pd

from addressee.evaluation.keys import BUCKET_NAMES, LEVELS, SPECIFICITY, bucket_key, class_key, level_key
from addressee.labels import CLASSES
from addressee.report import paper
from addressee.report.collect import SweepRuns

METRICS = ("recall", "precision", "f1")  # the order of the paper's Table III


def mean_std(values: pd.Series) -> tuple[float, float, int]:
    """Mean and population std in percent of the folds that have the metric, and how many do."""
    present = values.dropna().to_numpy(dtype=float) * 100
    if not len(present):
        return float("nan"), float("nan"), 0
    return float(present.mean()), float(present.std()), len(present)


def summarise(rows: pd.DataFrame, keys: dict) -> dict:
    """`mean_std` of each metric key (label → metric key), once per table cell and CSV row."""
    return {label: mean_std(_column(rows, key)) for label, key in keys.items()}


def cell(stats: tuple[float, float, int], total: int) -> str:
    mean, std, n = stats
    if n == 0:
        return "—"
    return f"{mean:.1f} ± {std:.1f}" + (f" (n={n})" if n < total else "")


def paper_cell(value: tuple[float, float] | float | None) -> str:
    if value is None:
        return "—"
    return f"{value[0]:.2f} ± {value[1]:.2f}" if isinstance(value, tuple) else f"{value:.2f}"


def folds_cell(sweep: SweepRuns, model: str) -> str:
    """'10' when complete; otherwise ⚠ with every expected fold that has no finished run, and why. With
    several seeds per fold: '10 (50 runs)', or ⚠ with the runs there are of those expected and the missing
    (fold, seed) combinations."""
    folds = sweep.folds_of(model)
    problems = sweep.problems_of(model)
    if not sweep.several_seeds():
        if problems.empty:
            return str(len(folds))
        missing = ", ".join(f"fold {int(r.fold)}: {r.status}" for r in problems.itertuples())
        return f"⚠ {len(folds)} of {len(folds) + len(problems)} ({missing})"
    runs = int((sweep.runs["model"] == model).sum())
    if problems.empty:
        return f"{len(folds)} ({runs} runs)"
    missing = ", ".join(f"fold {int(r.fold)} seed {int(r.seed)}: {r.status}" for r in problems.itertuples())
    return f"⚠ {len(folds)} ({runs} of {runs + len(problems)} runs; {missing})"


#: Columns of `SweepRuns.runs` that describe a run rather than score it.
RUN_COLUMNS = ("run_id", "status", "start", "params", "model", "fusion", "head", "fold", "seed")


def fold_means(rows: pd.DataFrame) -> pd.DataFrame:
    """One row per fold: each metric the mean over the fold's runs (its seeds) that logged it, the run
    columns those of the fold's first run, and `seeds` how many runs the fold has."""
    grouped = rows.groupby("fold", sort=False)
    metrics = [c for c in rows.columns if c not in RUN_COLUMNS]
    means = rows[["fold", *metrics]].apply(lambda c: c if c.name == "fold" else pd.to_numeric(c, errors="coerce"))
    first = grouped[[c for c in rows.columns if c in RUN_COLUMNS and c != "fold"]].first()
    table = first.join(means.groupby("fold", sort=False)[metrics].mean()).assign(seeds=grouped.size())
    return table.reset_index()


def _model_rows(sweep: SweepRuns, model: str) -> pd.DataFrame:
    """The model's runs, one row per fold: with several seeds per fold, `fold_means` of them."""
    rows = sweep.runs[sweep.runs["model"] == model]
    if not rows["fold"].duplicated().any():
        return rows
    return fold_means(rows)


def _models(sweep: SweepRuns, *heads: str | None) -> Iterator[tuple[str, str | None, str | None, pd.DataFrame]]:
    """(model, fusion, head, rows) for each model of the sweep, `rows` its `_model_rows`; when `heads` are
    given, only the models with one of them (None: a model without a finished run)."""
    for model in sweep.models():
        rows = _model_rows(sweep, model)
        fusion, head = (None, None) if rows.empty else (rows["fusion"].iloc[0], rows["head"].iloc[0])
        if not heads or head in heads:
            yield model, fusion, head, rows


def _records(fixed: dict, column: str, stats: dict) -> list[dict]:
    """The CSV rows of `summarise`'s `stats`: the `fixed` columns, then each label under `column` with its
    mean, std and number of folds."""
    return [{**fixed, column: label, "mean": mean, "std": std, "folds": n} for label, (mean, std, n) in stats.items()]


def _column(rows: pd.DataFrame, key: str) -> pd.Series:
    return rows[key] if key in rows else pd.Series(dtype=float)


def table2(sweep: SweepRuns, head: str = "three_class") -> tuple[str, pd.DataFrame]:
    """Table II: weighted F1 for sequences / utterances / first sequence, per model."""
    lines = [
        "| model | folds | " + " | ".join(LEVELS.values()) + " | paper: " + " | paper: ".join(LEVELS.values()) + " |",
        "|---|---|" + "---|" * (2 * len(LEVELS)),
    ]
    data = []
    for model, fusion, _, rows in _models(sweep, head, None):
        stats = summarise(rows, {level: level_key(level) for level in LEVELS})
        ours = [cell(v, len(rows)) for v in stats.values()]
        theirs = paper.TABLE2.get(fusion, {}) if head == "three_class" and fusion is not None else {}
        lines.append(
            f"| {model} | {folds_cell(sweep, model)} | "
            + " | ".join(ours)
            + " | "
            + " | ".join(paper_cell(theirs.get(level)) for level in LEVELS)
            + " |"
        )
        data += _records({"model": model}, "level", stats)
    return "\n".join(lines), pd.DataFrame(data, columns=["model", "level", "mean", "std", "folds"])


def table3(sweep: SweepRuns) -> tuple[str, pd.DataFrame]:
    """Table III: per-class recall / precision / F1 (sequences), per 3-class model."""
    lines = [
        "| model | class | recall | precision | F1 | paper: recall / precision / F1 |",
        "|---|---|---|---|---|---|",
    ]
    data = []
    for model, fusion, _, rows in _models(sweep, "three_class"):
        for name in CLASSES["three_class"]:
            stats = summarise(rows, {m: class_key(name, m) for m in METRICS})
            cells = [cell(v, len(rows)) for v in stats.values()]
            theirs = paper.TABLE3.get(fusion, {}).get(name) if fusion is not None else None
            lines.append(
                f"| {model} | {name} | "
                + " | ".join(cells)
                + f" | {' / '.join(f'{v:.2f}' for v in theirs) if theirs else '—'} |"
            )
            data += _records({"model": model, "class": name}, "metric", stats)
    return "\n".join(lines), pd.DataFrame(data, columns=["model", "class", "metric", "mean", "std", "folds"])


def incremental(sweep: SweepRuns) -> tuple[str, pd.DataFrame]:
    """Weighted F1 of the vote over an utterance's first 1, 2, 3 or all (> 3) sequences (method §8)."""
    names = {"0.8s": "0.8 s", "1.6s": "1.6 s", "2.4s": "2.4 s", "over2.4s": "over 2.4 s"}
    lines = [
        "| model | " + " | ".join(names.values()) + " | paper: " + " / ".join(names.values()) + " |",
        "|---|" + "---|" * (len(BUCKET_NAMES) + 1),
    ]
    data = []
    for model, fusion, head, rows in _models(sweep):
        stats = summarise(rows, {b: bucket_key(b) for b in BUCKET_NAMES})
        cells = [cell(v, len(rows)) for v in stats.values()]
        theirs = paper.INCREMENTAL.get(fusion) if head == "three_class" and fusion is not None else None
        lines.append(
            f"| {model} | " + " | ".join(cells) + f" | {' / '.join(f'{v:.2f}' for v in theirs) if theirs else '—'} |"
        )
        data += _records({"model": model}, "bucket", stats)
    return "\n".join(lines), pd.DataFrame(data, columns=["model", "bucket", "mean", "std", "folds"])


def exp2(sweep: SweepRuns) -> tuple[str, pd.DataFrame]:
    """Exp. 2: the binary head's ADDRESSED-class scores, specificity and weighted F1 per level."""
    keys = {
        "recall": class_key("ADDRESSED", "recall"),
        "precision": class_key("ADDRESSED", "precision"),
        "F1": class_key("ADDRESSED", "f1"),
        "specificity": SPECIFICITY,
        **{f"weighted F1, {v}": level_key(k) for k, v in LEVELS.items()},
    }
    theirs = {
        "recall": paper.EXP2["recall"],
        "precision": paper.EXP2["precision"],
        "F1": paper.EXP2["f1"],
        "specificity": None,
        **{f"weighted F1, {v}": paper.EXP2[k] for k, v in LEVELS.items()},
    }
    lines = ["| model | folds | " + " | ".join(keys) + " |", "|---|---|" + "---|" * len(keys)]
    data = []
    for model, fusion, _, rows in _models(sweep, "binary"):
        stats = summarise(rows, keys)
        lines.append(
            f"| {model} | {folds_cell(sweep, model)} | " + " | ".join(cell(v, len(rows)) for v in stats.values()) + " |"
        )
        if fusion == "intermediate":
            lines.append("| paper (intermediate) | 10 | " + " | ".join(paper_cell(v) for v in theirs.values()) + " |")
        data += _records({"model": model}, "score", stats)
    return "\n".join(lines), pd.DataFrame(data, columns=["model", "score", "mean", "std", "folds"])


def per_fold(sweep: SweepRuns) -> str:
    """Every model × fold: the sequence weighted F1 (with several seeds, the mean over the fold's seeds,
    ⚠ with how many of those expected it has), or why there is none."""
    folds = sorted({*sweep.runs["fold"], *sweep.problems["fold"]} - {-1})
    lines = ["| model | " + " | ".join(f"fold {f}" for f in folds) + " |", "|---|" + "---|" * len(folds)]
    several = sweep.several_seeds()
    for model in sweep.models():
        rows = _model_rows(sweep, model).set_index("fold")
        problems = sweep.problems_of(model).groupby("fold")["status"].agg(lambda s: ", ".join(dict.fromkeys(s)))
        cells = []
        for fold in folds:
            if fold in rows.index and level_key("sequence") in rows:
                text = f"{100 * rows.loc[fold, level_key('sequence')]:.1f}"
                if several and fold in problems.index:
                    have = int(rows.loc[fold, "seeds"]) if "seeds" in rows else 1
                    expected = have + int((sweep.problems_of(model)["fold"] == fold).sum())
                    text += f" ⚠ {have} of {expected} seeds"
                cells.append(text)
            else:
                cells.append(f"⚠ {problems.get(fold, 'not in sweep')}" if fold in problems.index else "")
        lines.append(f"| {model} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def has_head(sweep: SweepRuns, head: str) -> bool:
    return bool(np.any(sweep.runs["head"] == head)) if len(sweep.runs) else False


def explanations(sweep: SweepRuns) -> tuple[str, pd.DataFrame] | None:
    """The runs' explanation summaries (`evaluation.explain=true` or `python -m addressee.explain`): the
    face's share of each decision, overall and per true class, and the frame-importance profile, mean ±
    std over folds; None when no run of the sweep was explained."""
    key = "explain/modality/face_share"
    if key not in sweep.runs or sweep.runs[key].isna().all():
        return None
    classes = [c for c in CLASSES["three_class"] + CLASSES["binary"] if f"{key}/{c}" in sweep.runs]
    groups = {"all": key, **{c: f"{key}/{c}" for c in classes}}
    frames = sorted(
        {k for k in sweep.runs.columns if k.startswith("explain/frames/all/frame_")},
        key=lambda k: int(k.rsplit("_")[-1]),
    )
    header = " | ".join(f"face share, {g}" for g in groups)
    lines = [f"| model | folds explained | {header} | peak frame |", "|---|---|" + "---|" * (len(groups) + 1)]
    data = []
    for model, _, _, rows in _models(sweep):
        if key not in rows or rows[key].isna().all():
            continue
        stats = summarise(rows, groups)
        profile = summarise(rows, {k.rsplit("/", 1)[-1]: k for k in frames})
        peak = max(profile, key=lambda k: profile[k][0]) if profile else "—"
        n = int(rows[key].notna().sum())
        lines.append(
            f"| {model} | {n} of {len(rows)} | " + " | ".join(cell(v, n) for v in stats.values()) + f" | {peak} |"
        )
        data += _records({"model": model, "what": "face share"}, "group", stats)
        data += _records({"model": model, "what": "frame"}, "group", profile)
    return "\n".join(lines), pd.DataFrame(data, columns=["model", "what", "group", "mean", "std", "folds"])
