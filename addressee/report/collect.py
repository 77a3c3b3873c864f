"""A sweep's child runs from MLflow → one table of finished runs, plus what is missing or failed."""

from __future__ import annotations

import json
from dataclasses import dataclass

import pandas as pd
from mlflow import MlflowClient

from addressee import tracking
from addressee.errors import AddresseeError
from addressee.training import sweep_runs


@dataclass
class SweepRuns:
    name: str
    parent_id: str
    by: list[str]
    #: one row per (model, fold, seed): the latest FINISHED run — columns run_id, model, fold, seed (0 for a
    #: run that logged none), and every metric
    runs: pd.DataFrame
    #: one row per expected combination without a finished run — columns combination, model, fold, seed, status
    problems: pd.DataFrame
    n_children: int

    def models(self) -> list[str]:
        """Models in the order they were first run, then those that only have problems."""
        seen = list(dict.fromkeys([*self.runs["model"], *self.problems["model"]]))
        return [m for m in seen if isinstance(m, str)]

    def folds_of(self, model: str) -> list[int]:
        """The folds with at least one finished run of `model` (each fold once, whatever its seeds)."""
        return sorted(set(self.runs.loc[self.runs["model"] == model, "fold"]))

    def several_seeds(self) -> bool:
        """Whether the sweep has, or expected, runs with more than one seed: then a fold's runs are first
        averaged over their seeds wherever a table speaks of folds."""
        seeds = {*_column(self.runs, "seed"), *_column(self.problems, "seed")}
        return len(seeds) > 1

    def problems_of(self, model: str) -> pd.DataFrame:
        return self.problems[self.problems["model"] == model]


def model_label(params: dict[str, str], by: list[str]) -> str:
    return " · ".join(f"{params.get(k, '?')}" if k in ("fusion", "head") else f"{k}={params.get(k, '?')}" for k in by)


def load_sweep(client: MlflowClient, experiment: str, sweep: str, by: list[str]) -> SweepRuns:
    found = client.get_experiment_by_name(experiment)
    if found is None:
        raise AddresseeError(client.tracking_uri, f"has no MLflow experiment {experiment!r}")
    parent = sweep_runs.find_parent(client, found.experiment_id, sweep)
    if parent is None:
        names = sweep_runs.sweep_names(client, found.experiment_id)
        raise AddresseeError(
            client.tracking_uri, f"has no sweep named {sweep!r} in experiment {experiment!r} (sweeps there: {names})"
        )
    children = sweep_runs.children(client, found.experiment_id, parent.info.run_id)
    records = []
    for run in children:
        params = run.data.params
        records.append(
            {
                "run_id": run.info.run_id,
                "status": run.info.status,
                "start": run.info.start_time,
                "params": params,
                "fusion": params.get("fusion"),
                "head": params.get("head"),
                "fold": int(params["fold"]) if "fold" in params else -1,
                "seed": int(params["seed"]) if "seed" in params else 0,
                **run.data.metrics,
            }
        )
    varying = [k for k in by if len({str(r["params"].get(k)) for r in records}) > 1] or by[:1]
    for record in records:  # a key every run shares (one head, say) is left out of the model's name
        record["model"] = model_label(record["params"], varying)
    columns = ["run_id", "status", "start", "params", "model", "fusion", "head", "fold", "seed"]
    table = pd.DataFrame(records) if records else pd.DataFrame(columns=columns)
    finished = table[table["status"] == "FINISHED"].sort_values("start")
    latest = (
        finished.groupby(["model", "fold", "seed"], sort=False).tail(1).sort_values(["start"]).reset_index(drop=True)
    )
    expected = json.loads(parent.data.tags.get(tracking.EXPECTED_TAG, "null") or "null")
    problems = find_problems(table, expected or [], varying)
    return SweepRuns(sweep, parent.info.run_id, by, latest, problems, len(children))


def find_problems(table: pd.DataFrame, expected: list[dict], by: list[str]) -> pd.DataFrame:
    """Every expected combination with no FINISHED run: 'missing' (never started) or the status of its
    latest attempt (FAILED, KILLED, or RUNNING — killed without a chance to say so)."""
    rows = []
    for combination in expected:
        matches = table[table["params"].map(lambda p, c=combination: _agrees(p, c))]
        if (matches["status"] == "FINISHED").any():
            continue
        label = " ".join(f"{k}={v}" for k, v in combination.items())
        if len(matches):
            last = matches.sort_values("start").iloc[-1]
            rows.append(
                {
                    "combination": label,
                    "model": last["model"],
                    "fold": last["fold"],
                    "seed": last["seed"],
                    "status": last["status"],
                }
            )
        else:
            others = {k: v for k, v in combination.items() if k not in ("fold", "seed")}
            like = table[table["params"].map(lambda p, c=others: _agrees(p, c))]
            model = like["model"].iloc[0] if len(like) else model_label(combination, by)
            fold = int(combination.get("fold", -1))
            seed = int(combination["seed"]) if "seed" in combination else _only_seed(like)
            rows.append({"combination": label, "model": model, "fold": fold, "seed": seed, "status": "missing"})
    return pd.DataFrame(rows, columns=["combination", "model", "fold", "seed", "status"])


def _only_seed(runs: pd.DataFrame) -> int:
    """The seed a combination that does not sweep it ran with: that of its model's other runs (0 if none)."""
    seeds = sorted(set(_column(runs, "seed")))
    return int(seeds[0]) if seeds else 0


def _column(table: pd.DataFrame, name: str) -> list:
    return list(table[name]) if name in table else []


def _agrees(params: dict[str, str], combination: dict[str, str]) -> bool:
    return all(str(params.get(k)) == str(v) for k, v in combination.items())
