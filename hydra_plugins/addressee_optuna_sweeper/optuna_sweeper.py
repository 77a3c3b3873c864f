"""`hydra/sweeper=optuna`: Hydra's sweeper interface over an Optuna (≥ 4) study kept in a storage.

Each trial is one job of Hydra's launcher (basic, joblib, submitit…): its sampled values become overrides,
with `sweep.study`, `sweep.storage` and `sweep.trial` so that the job can report its validation loss per
epoch to the study and be pruned (addressee/training/trial.py). The study's storage, resuming, parallel
sweeps and stale trials: addressee/training/study.py. Options: docs/sweeps.md.

No `from __future__ import annotations` here: Hydra loads plugin modules outside `sys.modules`, where
dataclasses cannot resolve string annotations; and the config dataclasses say `Optional[...]`, the
spelling OmegaConf's structured configs read.
"""

import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional, cast

from hydra.core.config_store import ConfigStore
from hydra.plugins.sweeper import Sweeper
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig, OmegaConf


@dataclass
class TPE:
    _target_: str = "optuna.samplers.TPESampler"
    seed: Optional[int] = None
    n_startup_trials: int = 10
    multivariate: bool = False


@dataclass
class Random:
    _target_: str = "optuna.samplers.RandomSampler"
    seed: Optional[int] = None


@dataclass
class QMC:
    _target_: str = "optuna.samplers.QMCSampler"
    seed: Optional[int] = None
    qmc_type: str = "sobol"
    scramble: bool = True


@dataclass
class Median:
    _target_: str = "optuna.pruners.MedianPruner"
    n_startup_trials: int = 5
    n_warmup_steps: int = 0
    interval_steps: int = 1


@dataclass
class Percentile:
    _target_: str = "optuna.pruners.PercentilePruner"
    percentile: float = 25.0
    n_startup_trials: int = 5
    n_warmup_steps: int = 0


@dataclass
class Hyperband:
    _target_: str = "optuna.pruners.HyperbandPruner"
    min_resource: int = 1
    max_resource: Any = "auto"
    reduction_factor: int = 3


@dataclass
class SuccessiveHalving:
    _target_: str = "optuna.pruners.SuccessiveHalvingPruner"
    min_resource: Any = "auto"
    reduction_factor: int = 4


@dataclass
class Threshold:
    _target_: str = "optuna.pruners.ThresholdPruner"
    lower: Optional[float] = None
    upper: Optional[float] = None  # e.g. a validation loss no good trial is above after n_warmup_steps
    n_warmup_steps: int = 0


@dataclass
class OptunaSweeperConf:
    _target_: str = "hydra_plugins.addressee_optuna_sweeper.optuna_sweeper.OptunaSweeper"
    _recursive_: bool = False  # the sampler and pruner reach the sweeper as configs: it builds them per trial
    # _self_ first: the sampler and pruner chosen below (and by the command line) are merged over its nulls
    defaults: list[Any] = field(default_factory=lambda: ["_self_", {"sampler": "tpe"}, {"pruner": "median"}])
    sampler: Any = None
    pruner: Any = None  # none: never prune
    direction: str = "minimize"  # of what the job returns (train.py: the mean validation loss of its folds)
    storage: Optional[str] = None  # null: sqlite:///<the sweep's folder>/optuna.db
    study_name: Optional[str] = None  # null: the sweep's name
    n_trials: int = 20  # finished or pruned trials the study should hold; a rerun runs only the missing ones
    n_jobs: int = 1  # trials launched at once (the launcher runs them: basic in turn, joblib in parallel…)
    params: Optional[dict[str, str]] = None  # key: search space (choice, range, interval, tag(log, …))


_store = ConfigStore.instance()
_store.store(group="hydra/sweeper", name="optuna", node=OptunaSweeperConf, provider="addressee")
for _name, _node in {"tpe": TPE, "random": Random, "qmc": QMC}.items():
    _store.store(group="hydra/sweeper/sampler", name=_name, node=_node, provider="addressee")
for _name, _node in {
    "median": Median,
    "percentile": Percentile,
    "hyperband": Hyperband,
    "threshold": Threshold,
}.items():
    _store.store(group="hydra/sweeper/pruner", name=_name, node=_node, provider="addressee")
_store.store(group="hydra/sweeper/pruner", name="successive_halving", node=SuccessiveHalving, provider="addressee")
_store.store(group="hydra/sweeper/pruner", name="none", node={}, provider="addressee")


class OptunaSweeper(Sweeper):
    """Asks the study for trials `n_jobs` at a time, launches them, tells the study how each ended."""

    def __init__(self, sampler: Any, pruner: Any, direction: str, storage: str | None, study_name: str | None,
                 n_trials: int, n_jobs: int, params: Any) -> None:  # fmt: skip
        self.options = {"sampler": sampler, "pruner": pruner, "storage": storage, "study_name": study_name}
        self.direction, self.n_trials, self.n_jobs = direction, n_trials, n_jobs
        self.params = OmegaConf.to_container(params, resolve=True) if isinstance(params, DictConfig) else params
        self.config: DictConfig | None = None
        self.hydra_context: HydraContext | None = None

    def setup(self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig) -> None:
        from hydra.core.plugins import Plugins

        from addressee.errors import AddresseeError

        self.config, self.hydra_context = config, hydra_context
        self.launcher = Plugins.instance().instantiate_launcher(
            config=config, hydra_context=hydra_context, task_function=task_function
        )
        try:
            self._check(config)
        except AddresseeError as err:  # bad input: one line, exit 2, nothing written to a study
            print(f"error: {err}", file=sys.stderr)
            sys.exit(2)

    def _check(self, config: DictConfig) -> None:
        from hydra.errors import HydraException

        from addressee.errors import AddresseeError
        from addressee.training import study

        if self.direction not in ("minimize", "maximize"):
            raise AddresseeError("hydra.sweeper.direction", f"is {self.direction!r}; expected minimize or maximize")
        for key, low in (("n_trials", 1), ("n_jobs", 1)):
            if not isinstance(getattr(self, key), int) or getattr(self, key) < low:
                raise AddresseeError(f"hydra.sweeper.{key}", f"is {getattr(self, key)!r}; expected a whole number ≥ 1")
        params = cast(dict[str, str] | None, self.params)
        self.space, self.fixed = study.search_space(params, list(config.hydra.overrides.task))
        if not self.space:
            raise AddresseeError("hydra.sweeper.params", "is empty: nothing to search (docs/sweeps.md)")
        self.sampler_for = self._builder("sampler")
        self.sampler_for(0)
        self.pruner = self._builder("pruner")(None)
        try:  # every key of the space exists: a job that could not compose would fail every trial
            first = [study.override_text(k, _first(d)) for k, d in self.space.items()]
            self.validate_batch_is_legal([self.fixed + first])
        except HydraException as err:
            raise AddresseeError("the search space", str(err).strip().splitlines()[0]) from None
        self.url, self.name = study.location(config)
        self.storage = study.open_storage(self.url)

    def _builder(self, what: str) -> Any:
        """seed → the configured sampler (or pruner: no seed) as Optuna's object; one line if it is not one."""
        from hydra.utils import instantiate

        from addressee.errors import AddresseeError

        node = self.options[what]
        if not node or not node.get("_target_"):
            return lambda seed: None
        base = node.get("seed") if what == "sampler" else None

        def build(offset: Any) -> Any:
            extra = {"seed": base + offset} if base is not None and offset is not None else {}
            try:
                return instantiate(node, **extra)
            except Exception as err:
                cause = err.__cause__ or err
                text = str(cause).strip().splitlines()[0] if str(cause).strip() else type(cause).__name__
                raise AddresseeError(f"hydra.sweeper.{what}", f"{node.get('_target_')}: {text[:300]}") from None

        return build

    def sweep(self, arguments: list[str]) -> Any:
        import optuna

        from addressee.training import study as s

        optuna.logging.set_verbosity(optuna.logging.WARNING)  # the sweep prints its own lines
        pruner = self.pruner or optuna.pruners.NopPruner()
        with s.asking(self.url):
            the_study = optuna.create_study(
                storage=self.storage, study_name=self.name, direction=cast(Any, self.direction), pruner=pruner,
                load_if_exists=True,
            )  # fmt: skip
        stale = s.fail_stale(the_study)
        before = s.counted(the_study)
        print(
            f"Optuna study {self.name} in {self.url}: {before} of {self.n_trials} trials there"
            + (f"; trials {stale} of sweep processes that ended marked failed" if stale else "")
        )
        asked, job = 0, 0
        reseed = lambda n: self.sampler_for(n) or optuna.samplers.TPESampler(seed=n)  # noqa: E731
        while asked < self.n_trials:  # at most n_trials asks a sweep, whatever their fate: no endless loop
            with s.asking(self.url):
                room = self.n_trials - s.counted(the_study)
                trials = [s.ask(the_study, self.space, reseed) for _ in range(min(self.n_jobs, room))]
            if not trials:
                break
            asked += len(trials)
            batch = [self._overrides(t) for t in trials]
            with s.Heartbeat(the_study, [t._trial_id for t in trials]):
                assert self.launcher is not None  # setup made it
                returns = self.launcher.launch(batch, initial_job_idx=job)
            job += len(trials)
            for trial, ret in zip(trials, returns, strict=True):
                self._tell(the_study, trial, ret)
        return self._finish(the_study, asked)

    def _overrides(self, trial: Any) -> list[str]:
        from addressee.training.study import override_text

        sampled = [override_text(k, v) for k, v in trial.params.items()]
        link = [override_text("sweep.study", self.name), override_text("sweep.storage", self.url)]
        return [*self.fixed, *sampled, *link, f"sweep.trial={trial.number}"]

    def _tell(self, the_study: Any, trial: Any, ret: Any) -> None:
        from optuna.trial import TrialState

        from addressee.training.study import outcome

        state, value = outcome(ret._return_value)
        # skip_if_finished: another sweep may have failed the trial meanwhile, had its heartbeat stalled
        if state == "complete":
            the_study.tell(trial, value, skip_if_finished=True)
            print(f"trial {trial.number}: {value:.5g}  {trial.params}")
        else:
            end = TrialState.PRUNED if state == "pruned" else TrialState.FAIL
            the_study.tell(trial, state=end, skip_if_finished=True)
            print(f"trial {trial.number}: {state}  {trial.params}")

    def _finish(self, the_study: Any, asked: int) -> Any:
        from optuna.trial import TrialState

        from addressee.files import atomic_file

        trials = the_study.get_trials(deepcopy=False)
        count = {state: sum(t.state == state for t in trials) for state in TrialState}
        parts = ", ".join(f"{n} {state.name.lower()}" for state, n in count.items() if n)
        print(f"Optuna study {self.name}: {len(trials)} trials ({parts}), {asked} of them run by this sweep")
        if not count[TrialState.COMPLETE]:
            return None
        best = the_study.best_trial
        print(f"best: trial {best.number}, value {best.value:.5g}, {best.params}")
        assert self.config is not None
        results = {"name": self.name, "storage": self.url, "best_trial": best.number, "best_value": best.value}
        results["best_params"] = dict(best.params)
        out = Path(self.config.hydra.sweep.dir) / "optimization_results.yaml"
        out.parent.mkdir(parents=True, exist_ok=True)
        with atomic_file(out) as tmp:
            OmegaConf.save(OmegaConf.create(results), tmp)
        return results


def _first(distribution: Any) -> Any:
    """A value of the distribution (to check that its key composes)."""
    return distribution.choices[0] if hasattr(distribution, "choices") else distribution.low
