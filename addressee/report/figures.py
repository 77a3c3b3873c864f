"""The paper's Figures 4–6 from the report's tables: bars with error bars, a per-class spider plot, and
the incremental curve — ours solid, the paper's (method §9) hollow or dashed beside them."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib
import numpy as np
import pandas as pd

from addressee.evaluation.keys import BUCKET_NAMES, LEVELS
from addressee.report import paper
from addressee.report.tables import METRICS

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

COLOURS = matplotlib.color_sequences["tab10"]  # the tab10 colormap's colours


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def bars(data: pd.DataFrame, references: Mapping[str, Mapping], path: Path, title: str) -> Path:
    """Weighted F1 per model and level, mean ± std over folds; the paper's (`references`: model →
    level → (mean, std) or mean) as black diamonds."""
    models = list(dict.fromkeys(data["model"]))
    fig, ax = plt.subplots(figsize=(max(6, 1.9 * len(models)), 4))
    width = 0.8 / len(LEVELS)
    for j, (level, name) in enumerate(LEVELS.items()):
        rows = data[data["level"] == level].set_index("model").reindex(models)
        x = np.arange(len(models)) + (j - 1) * width
        ax.bar(x, rows["mean"], width, yerr=rows["std"], capsize=3, label=name, color=COLOURS[j])
        theirs = [references.get(m, {}).get(level) for m in models]
        theirs = [t if t is None or isinstance(t, tuple) else (t, 0.0) for t in theirs]
        shown = [(xi, t) for xi, t in zip(x, theirs, strict=True) if t is not None]
        if shown:
            ax.errorbar(
                [s[0] for s in shown],
                [s[1][0] for s in shown],
                yerr=[s[1][1] for s in shown],
                fmt="D",
                color="black",
                markersize=4,
                capsize=2,
                label="paper" if j == 0 else None,
            )
    ax.set_xticks(np.arange(len(models)), models)
    ax.set_ylabel("weighted F1 (%)")
    ax.set_ylim(0, 100)
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8, ncol=4, loc="lower right")
    return _save(fig, path)


def spider(data: pd.DataFrame, fusions: dict[str, str], path: Path, title: str) -> Path:
    """Per-class recall / precision / F1 (sequences), one polygon per model: ours left, the paper's right."""
    classes = list(dict.fromkeys(data["class"]))
    axes_names = [f"{c}\n{m}" for c in classes for m in METRICS]
    angles = np.linspace(0, 2 * np.pi, len(axes_names), endpoint=False).tolist()
    models = list(dict.fromkeys(data["model"]))
    fig, axs = plt.subplots(1, 2, figsize=(10, 5), subplot_kw={"projection": "polar"})
    for i, model in enumerate(models):
        rows = data[data["model"] == model].set_index(["class", "metric"])["mean"]
        values = [rows.get((c, m), np.nan) for c in classes for m in METRICS]
        axs[0].plot(angles + angles[:1], values + values[:1], color=COLOURS[i], label=model)
        theirs = paper.TABLE3.get(fusions.get(model, ""))
        if theirs:
            ref = [theirs[c][METRICS.index(m)] for c in classes for m in METRICS]
            axs[1].plot(angles + angles[:1], ref + ref[:1], color=COLOURS[i], linestyle="--", label=model)
    for ax, name in zip(axs, ("this sweep", "the paper (Vernissage)"), strict=True):
        ax.set_xticks(angles, axes_names, fontsize=7)
        ax.set_ylim(0, 100)
        ax.tick_params(axis="y", labelsize=7)
        ax.set_rlabel_position(100)
        ax.set_title(name, fontsize=10)
    axs[0].legend(fontsize=7, loc="lower left", bbox_to_anchor=(-0.15, -0.15))
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def incremental_curve(data: pd.DataFrame, fusions: dict[str, str], path: Path, title: str) -> Path:
    """Weighted F1 of the vote after 0.8 / 1.6 / 2.4 / over 2.4 s of an utterance; the paper's dashed."""
    models = list(dict.fromkeys(data["model"]))
    fig, ax = plt.subplots(figsize=(6, 4))
    x = np.arange(len(BUCKET_NAMES))
    for i, model in enumerate(models):
        rows = data[data["model"] == model].set_index("bucket").reindex(BUCKET_NAMES)
        ax.errorbar(x, rows["mean"], yerr=rows["std"], color=COLOURS[i], marker="o", capsize=3, label=model)
        theirs = paper.INCREMENTAL.get(fusions.get(model, ""))
        if theirs:
            ax.plot(x, theirs, color=COLOURS[i], linestyle="--", marker="x", alpha=0.7)
    ax.set_xticks(x, ["0.8 s", "1.6 s", "2.4 s", "> 2.4 s"])
    ax.set_xlabel("speech heard so far")
    ax.set_ylabel("weighted F1 (%)")
    ax.set_title(title + "\n(dashed: the paper)", fontsize=10)
    ax.legend(fontsize=8)
    return _save(fig, path)


def explanations(data: pd.DataFrame, path: Path, title: str) -> Path:
    """Left: the face's share of the decisions per model (the rest is the pose's); right: each model's
    frame-importance profile over the 0.8 s window. Means over folds, in percent, ± std."""
    models = list(dict.fromkeys(data["model"]))
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 3.8))
    shares = data[(data["what"] == "face share") & (data["group"] == "all")].set_index("model").reindex(models)
    left.bar(models, shares["mean"], yerr=shares["std"], color=COLOURS[0], capsize=3, label="face")
    left.bar(models, 100 - shares["mean"], bottom=shares["mean"], color=COLOURS[1], label="pose")
    left.set_ylabel("share of the decision (%)")
    left.set_ylim(0, 100)
    left.tick_params(axis="x", rotation=20, labelsize=8)
    left.legend(fontsize=8)
    left.set_title("modality share (Shapley values)", fontsize=10)
    for i, model in enumerate(models):
        rows = data[(data["model"] == model) & (data["what"] == "frame")]
        x = rows["group"].str.removeprefix("frame_").astype(int)
        right.errorbar(x, rows["mean"], yerr=rows["std"], color=COLOURS[i], marker="o", capsize=3, label=model)
    right.set_xlabel("frame of the 0.8 s window")
    right.set_ylabel("share of |occlusion effect| (%)")
    right.set_title("frame importance", fontsize=10)
    right.legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def forest(data: pd.DataFrame, levels: Mapping[str, str], path: Path, title: str) -> Path:
    """Each model pair's difference per level (`data`: compare_differences.csv's rows, in percentage
    points) as a point with its 95 % bootstrap interval, one colour per level; a vertical line at 0."""
    shown = data[data["n_pairs"] > 0].reset_index(drop=True)
    fig, ax = plt.subplots(figsize=(7, max(2.5, 0.32 * len(shown) + 1.2)))
    y = np.arange(len(shown))[::-1]
    for j, level in enumerate(levels):
        rows = shown["level"] == level
        if not rows.any():
            continue
        estimate = shown.loc[rows, "estimate"].to_numpy()
        low, high = shown.loc[rows, "low"].to_numpy(), shown.loc[rows, "high"].to_numpy()
        spread = np.clip([estimate - low, high - estimate], 0, None)  # a percentile interval may miss the point
        ax.errorbar(
            estimate, y[rows.to_numpy()], xerr=spread, fmt="o", color=COLOURS[j], capsize=3, label=levels[level]
        )
    ax.axvline(0, color="black", linewidth=0.8)
    ax.set_yticks(y, [f"{r.a} − {r.b}, {levels.get(r.level, r.level)}" for r in shown.itertuples()], fontsize=8)
    ax.set_xlabel("difference in weighted F1 (percentage points), 95 % bootstrap interval")
    ax.set_title(title, fontsize=10)
    if len(shown):
        ax.legend(fontsize=8, loc="best")
    return _save(fig, path)
