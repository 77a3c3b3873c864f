"""python -m addressee.report --sweep exp1 [--sweep exp2] [--out DIR] [--by fusion head] [...]

Reads a sweep's child runs from MLflow (the parent run that `python train.py -m sweep=...` made) and
writes the paper's tables — Table II (weighted F1 per level), Table III (per class), the incremental
buckets, Exp. 2's binary scores, every fold — as Markdown and CSV, and its figures as PNG, with the
paper's numbers (method §9) beside ours. Missing or failed folds are flagged ⚠, never silently averaged.
Models run on the same folds and seeds are also compared pair by pair (the follow-up paper's protocol,
method §14, with paired bootstrap intervals; `compare.py`). The report is also logged to each sweep's
parent run (artifacts under report/).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import pandas as pd
from mlflow import MlflowClient

from addressee import tracking
from addressee.errors import AddresseeError, exit_on_error
from addressee.files import atomic_dir
from addressee.paths import outputs_dir
from addressee.report import compare, figures, optuna_study, paper, tables
from addressee.report.collect import SweepRuns, load_sweep
from addressee.schemas import check
from addressee.schemas.report import options

SYNTHETIC_NOTE = (
    "> These runs used the embedded **synthetic corpus**, a test bed: its scores say whether the code "
    "learns what the generator puts in, nothing about real people. The paper's numbers are on Vernissage."
)


EXPLAIN_NOTE = (
    "Face share: the face's exact Shapley value over the two modalities, |φ_face| / (|φ_face| + |φ_pose|), "
    "averaged over a run's explained test sequences; the pose holds the rest. Peak frame: the frame of the "
    "0.8 s window whose occlusion changes the decision most, on average. Methods and sanity checks: "
    "docs/explain.md."
)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="python -m addressee.report", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--sweep", nargs="+", required=True, help="sweep name(s) (`sweep.name`), e.g. exp1 exp2")
    parser.add_argument("--experiment", default="addressee", help="MLflow experiment (default: addressee)")
    parser.add_argument(
        "--tracking-uri",
        default=None,
        help="MLflow tracking URI ($MLFLOW_TRACKING_URI wins when set; default: sqlite:///outputs/mlflow.db)",
    )
    parser.add_argument("--out", default=None, help="report folder (default: outputs/reports/<sweeps>)")
    parser.add_argument(
        "--by",
        nargs="+",
        default=["fusion", "head"],
        help="run params that tell models apart (default: fusion head; e.g. model.merge.pose_repeat)",
    )
    parser.add_argument("--no-log", action="store_true", help="do not log the report to the parent runs")
    return parser.parse_args(argv)


SEEDS_NOTE = (
    "Several seeds per fold: the tables below first average a fold's seeds, so their ± is the std over "
    "folds of those means; the protocol's mean ± std over seeds is in the comparison section."
)


def is_synthetic(sweep: SweepRuns) -> bool:
    """Whether any run used trained on the embedded synthetic corpus."""
    return any(p.get("data") == "synthetic" for p in sweep.runs.get("params", []))


def comparison_of(sweep: SweepRuns) -> compare.Comparison | None:
    """The models compared on the same folds and seeds, when at least two of them share at least
    `compare.MIN_SHARED` (fold, seed) units; None otherwise."""
    models = sweep.models()
    if not len(sweep.runs) or not compare.comparable(sweep.runs, models):
        return None
    return compare.compare(sweep.runs, models)


def comparison_section(sweep: SweepRuns, out: Path, prefix: str) -> list[str]:
    """The comparison's Markdown, with compare_models.csv, compare_differences.csv and the forest plot
    written into `out`; no lines when the sweep has no two models on shared folds and seeds."""
    comparison = comparison_of(sweep)
    if comparison is None:
        return []
    comparison.models_frame().to_csv(out / f"{prefix}compare_models.csv", index=False)
    differences = comparison.differences_frame()
    differences.to_csv(out / f"{prefix}compare_differences.csv", index=False)
    title = f"{sweep.name}: paired differences, later model − earlier model"
    figure = figures.forest(differences, compare.LEVELS, out / f"{prefix}compare_differences.png", title)
    return compare.markdown(comparison, figure.name, is_synthetic(sweep))


def sweep_section(sweep: SweepRuns, out: Path, prefix: str, client: MlflowClient | None = None) -> list[str]:
    """One sweep's tables (Markdown + CSV) and figures, written into `out`; returns the Markdown lines.
    With the MLflow client, an Optuna sweep's study is added (`optuna_study.py`)."""
    fusions = {m: f for m, f in zip(sweep.runs["model"], sweep.runs["fusion"], strict=True)}
    synthetic = is_synthetic(sweep)
    several = sweep.several_seeds()
    kept = (
        "the latest finished run per model, fold and seed" if several else "the latest finished run per model and fold"
    )
    lines = [
        f"## Sweep `{sweep.name}`",
        "",
        f"MLflow parent run `{sweep.parent_id}`: {sweep.n_children} child runs, "
        f"{len(sweep.runs)} used ({kept}), "
        f"{len(sweep.problems)} expected runs without a result.",
        "",
    ]
    if synthetic:
        lines += [SYNTHETIC_NOTE, ""]
    if several:
        lines += [SEEDS_NOTE, ""]
    lines += settings_table(sweep)
    if client is not None:
        lines += optuna_study.study_section(client, sweep.parent_id, out, prefix)
    if tables.has_head(sweep, "three_class"):
        text, data = tables.table2(sweep)
        data.to_csv(out / f"{prefix}table2.csv", index=False)
        references = {m: paper.TABLE2.get(f, {}) for m, f in fusions.items()}
        bars = figures.bars(data, references, out / f"{prefix}table2.png", f"{sweep.name}: weighted F1 (mean ± std)")
        lines += ["### Table II: weighted F1 (%), mean ± std over folds", "", text, "", f"![Table II]({bars.name})", ""]
        text, data = tables.table3(sweep)
        data.to_csv(out / f"{prefix}table3.csv", index=False)
        web = figures.spider(data, fusions, out / f"{prefix}per_class.png", f"{sweep.name}: per class (sequences)")
        lines += ["### Table III: per class (sequences), %", "", text, "", f"![per class]({web.name})", ""]
    text, data = tables.incremental(sweep)
    data.to_csv(out / f"{prefix}incremental.csv", index=False)
    curve = figures.incremental_curve(data, fusions, out / f"{prefix}incremental.png", f"{sweep.name}: incremental")
    lines += ["### Incremental: weighted F1 (%) by speech heard", "", text, "", f"![incremental]({curve.name})", ""]
    if tables.has_head(sweep, "binary"):
        text, data = tables.exp2(sweep)
        data.to_csv(out / f"{prefix}exp2.csv", index=False)
        levels = data[data["score"].str.startswith("weighted F1, ")].copy()
        levels["level"] = levels["score"].map({f"weighted F1, {v}": k for k, v in tables.LEVELS.items()})
        paper_means = {m: {k: paper.EXP2[k] for k in tables.LEVELS} for m, f in fusions.items() if f == "intermediate"}
        binary = figures.bars(levels, paper_means, out / f"{prefix}exp2.png", f"{sweep.name}: binary head, weighted F1")
        lines += ["### Exp. 2: binary head (ADDRESSED is the positive class), %", "", text, ""]
        lines += [f"![Exp. 2]({binary.name})", ""]
    explained = tables.explanations(sweep)
    if explained is not None:
        text, data = explained
        data.to_csv(out / f"{prefix}explanations.csv", index=False)
        figure = figures.explanations(data, out / f"{prefix}explanations.png", f"{sweep.name}: what decided")
        lines += ["### Explanations: which modality and which frames decided (%), mean ± std over folds", ""]
        lines += [EXPLAIN_NOTE, "", text, "", f"![explanations]({figure.name})", ""]
    lines += comparison_section(sweep, out, prefix)
    every = "### Every fold: sequence weighted F1 (%)" + (", mean over the fold's seeds" if several else "")
    lines += [every, "", tables.per_fold(sweep), ""]
    if len(sweep.problems):
        lines += ["### ⚠ Expected runs without a result", "", "| run | status |", "|---|---|"]
        lines += [f"| {r.combination} | {r.status} |" for r in sweep.problems.itertuples()]
        lines += [""]
    columns = [c for c in sweep.runs.columns if c not in ("params",)]
    sweep.runs[columns].to_csv(out / f"{prefix}runs.csv", index=False)
    return lines


#: Params that name a run or say where it went, not how it was trained.
NOT_SETTINGS = (
    "fold",
    "data.fold",
    "model",
    "fusion",
    "head",
    "data.labeling",
    "git_commit",
    "n_params",
    "output_dir",
)


def settings_table(sweep: SweepRuns) -> list[str]:
    """The run settings that differ between models (say, more epochs for one of them), so that a table
    never compares unlike runs without saying so. Fusion and model parameters are left out: they define
    the model; so is the seed when every model ran the same seeds."""
    params = pd.DataFrame([p for p in sweep.runs["params"]], index=sweep.runs["model"])
    keep = [
        c
        for c in params.columns
        if c not in NOT_SETTINGS and not c.startswith(("fusion.", "model.", "logger.", "sweep."))
    ]
    differing = [c for c in keep if params[c].astype(str).nunique() > 1]
    if "seed" in differing and params["seed"].astype(str).groupby(level=0).agg(frozenset).nunique() == 1:
        differing.remove("seed")  # several seeds, the same for every model
    if not differing:
        return []
    lines = ["Settings that differ between the runs used:", "", "| model | " + " | ".join(differing) + " |"]
    lines.append("|---|" + "---|" * len(differing))
    for model, group in params[differing].astype(str).groupby(level=0, sort=False):
        cells = [", ".join(sorted(set(group[c]))) for c in differing]
        lines.append(f"| {model} | " + " | ".join(cells) + " |")
    return [*lines, ""]


def write_report(client: MlflowClient, args: argparse.Namespace, out: Path) -> tuple[Path, list[SweepRuns]]:
    """Every requested sweep's section into one report.md, written to a temporary folder, then renamed."""
    loaded = [load_sweep(client, args.experiment, name, list(args.by)) for name in args.sweep]
    with atomic_dir(out) as tmp:
        lines = [
            f"# Report: {', '.join(args.sweep)}",
            "",
            f"Generated {time.strftime('%Y-%m-%d %H:%M')} by "
            f"`python -m addressee.report --sweep {' '.join(args.sweep)}` "
            f"from `{tracking.display_uri(client.tracking_uri)}`, "
            f"experiment `{args.experiment}`. Scores in percent; std over folds is the population std; "
            "⚠ marks a model with folds missing or failed (averaged over the rest).",
            "",
        ]
        for sweep in loaded:
            prefix = f"{sweep.name}_" if len(loaded) > 1 else ""
            lines += sweep_section(sweep, tmp, prefix, client)
        (tmp / "report.md").write_text("\n".join(lines))
    return out / "report.md", loaded


def print_comparison(sweep: SweepRuns) -> None:
    """The comparison's statements, one a line (nothing when the sweep has no two models to compare)."""
    comparison = comparison_of(sweep)
    if comparison is None:
        return
    caveat = " (synthetic corpus: these numbers test the code, not how the models do on people)"
    print(f"  models compared on the same folds and seeds{caveat if is_synthetic(sweep) else ''}, in points:")
    for statement in comparison.statements():
        print(f"    {statement}")


@exit_on_error
def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    check("report", options(vars(args)))
    uri = args.tracking_uri or tracking.resolve_uri()  # an explicit --tracking-uri wins
    if uri.startswith("sqlite:///") and not Path(uri.removeprefix("sqlite:///")).is_file():
        raise AddresseeError(uri.removeprefix("sqlite:///"), "MLflow database is missing (no run logged there yet)")
    tracking.check_server(uri, "start it, or point MLFLOW_TRACKING_URI (or --tracking-uri) elsewhere")
    client = MlflowClient(uri)
    out = Path(args.out) if args.out else outputs_dir() / "reports" / "-".join(args.sweep)
    report, loaded = write_report(client, args, out)
    for sweep in loaded:
        flag = f", ⚠ {len(sweep.problems)} expected runs without a result" if len(sweep.problems) else ""
        print(f"sweep {sweep.name}: {len(sweep.runs)} runs over {len(sweep.models())} models{flag}")
        print_comparison(sweep)
        if not args.no_log:
            client.log_artifacts(sweep.parent_id, str(out), artifact_path="report")
    print(f"report: {report}")


if __name__ == "__main__":
    main()
