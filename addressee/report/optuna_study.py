"""The Optuna study behind a sweep (`sweep=optuna`), in the report: its trials by state, the best trial,
the parameters' importances and the optimisation history as a figure. The sweep's parent run names the
study and its storage (tags `optuna.study`, `optuna.storage`)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402
from mlflow import MlflowClient  # noqa: E402

from addressee.errors import AddresseeError  # noqa: E402
from addressee.training.trial import STORAGE_TAG, STUDY_TAG  # noqa: E402

#: Importances need this many finished trials (fewer say nothing about the parameters).
MIN_FOR_IMPORTANCE = 3


def load_study(client: MlflowClient, parent_id: str) -> Any | None:
    """The study the sweep's parent names, or None for a sweep that is not an Optuna study."""
    tags = client.get_run(parent_id).data.tags
    if STUDY_TAG not in tags:
        return None
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        return optuna.load_study(study_name=tags[STUDY_TAG], storage=tags[STORAGE_TAG])
    except Exception as err:  # the storage moved or was deleted since the sweep ran
        problem = f"the sweep's Optuna study {tags[STUDY_TAG]} cannot be read: {str(err).splitlines()[0][:300]}"
        raise AddresseeError(tags[STORAGE_TAG], problem) from None


def importances(study: Any) -> dict[str, float]:
    """Each parameter's share of the objective's variation among the good trials (Optuna's PED-ANOVA,
    which needs no extra package); empty with fewer than `MIN_FOR_IMPORTANCE` finished trials."""
    import optuna
    from optuna.importance import PedAnovaImportanceEvaluator
    from optuna.trial import TrialState

    if len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))) < MIN_FOR_IMPORTANCE:
        return {}
    return dict(optuna.importance.get_param_importances(study, evaluator=PedAnovaImportanceEvaluator()))


def history_figure(study: Any, path: Path) -> Path:
    """The objective of every finished trial by trial number, the best so far as a line, pruned trials at
    their last reported value and failed ones on the axis."""
    from optuna.trial import TrialState

    trials = study.get_trials(deepcopy=False)
    fig, ax = plt.subplots(figsize=(7, 3.6))
    done = [t for t in trials if t.state == TrialState.COMPLETE]
    ax.plot([t.number for t in done], [t.value for t in done], "o", color="C0", label="finished")
    best, line = math.inf if study.direction.name == "MINIMIZE" else -math.inf, []
    pick = min if study.direction.name == "MINIMIZE" else max
    for trial in done:
        best = pick(best, trial.value)
        line.append((trial.number, best))
    if line:
        ax.step(*zip(*line, strict=True), where="post", color="C1", label="best so far")
    pruned = [t for t in trials if t.state == TrialState.PRUNED and t.intermediate_values]
    if pruned:
        last = [t.intermediate_values[max(t.intermediate_values)] for t in pruned]
        ax.plot([t.number for t in pruned], last, "x", color="C3", label="pruned (last reported)")
    failed = [t.number for t in trials if t.state == TrialState.FAIL]
    if failed:
        ax.plot(failed, [ax.get_ylim()[0]] * len(failed), "|", color="k", markersize=12, label="failed")
    ax.set_xlabel("trial")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel("objective (mean val/loss)" if study.direction.name == "MINIMIZE" else "objective")
    ax.set_title(f"Optuna study {study.study_name}")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def study_section(client: MlflowClient, parent_id: str, out: Path, prefix: str) -> list[str]:
    """The study's Markdown (and `<prefix>optuna_history.png`, `<prefix>optuna_trials.csv` in `out`); no
    lines for a sweep that is not an Optuna study."""
    from optuna.trial import TrialState

    study = load_study(client, parent_id)
    if study is None:
        return []
    trials = study.get_trials(deepcopy=False)
    counts = ", ".join(f"{n} {s.name.lower()}" for s in TrialState if (n := sum(t.state == s for t in trials)))
    lines = [f"### Optuna study `{study.study_name}`", "", f"{len(trials)} trials: {counts}.", ""]
    study.trials_dataframe().to_csv(out / f"{prefix}optuna_trials.csv", index=False)
    if any(t.state == TrialState.COMPLETE for t in trials):
        best = study.best_trial
        lines += [f"Best: trial {best.number}, objective {best.value:.5g} ({study.direction.name.lower()}d).", ""]
        lines += ["| parameter | best value | importance |", "|---|---|---|"]
        shares = importances(study)
        for name, value in best.params.items():
            share = f"{shares[name]:.2f}" if name in shares else "—"
            shown = f"{value:.5g}" if isinstance(value, float) else str(value)
            lines.append(f"| {name} | {shown} | {share} |")
        if not shares:
            lines += ["", f"(importances need at least {MIN_FOR_IMPORTANCE} finished trials)"]
        lines += [""]
    figure = history_figure(study, out / f"{prefix}optuna_history.png")
    return [*lines, f"![optimisation history]({figure.name})", ""]
