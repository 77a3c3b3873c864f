"""A run that is one trial of an Optuna study (`sweep.study`, `sweep.storage`, `sweep.trial`, set by the
sweeper `hydra/sweeper=optuna`): it reports its validation loss after every epoch to the study, stops when
the study's pruner says so (`TrialPruned`, which the sweeper tells the study), and carries the study's
name and the trial's number as MLflow tags. The study side: study.py."""

from __future__ import annotations

from typing import Any

import lightning as L
from omegaconf import DictConfig

from addressee.models.module import VAL_LOSS

STUDY_TAG = "optuna.study"
TRIAL_TAG = "optuna.trial"
STORAGE_TAG = "optuna.storage"
STATE_TAG = "optuna.state"  # PRUNED on a run that the study's pruner stopped


def is_trial(cfg: DictConfig) -> bool:
    return cfg.sweep.get("trial") is not None


def trial_tags(cfg: DictConfig) -> dict[str, str]:
    """The MLflow tags linking a run to its study and trial (none outside a study)."""
    if not is_trial(cfg):
        return {}
    return {STUDY_TAG: str(cfg.sweep.study), TRIAL_TAG: str(cfg.sweep.trial), STORAGE_TAG: str(cfg.sweep.storage)}


def is_pruned(err: BaseException) -> bool:
    """Whether `err` is Optuna's TrialPruned (without importing Optuna for runs that are not trials)."""
    return type(err).__name__ == "TrialPruned" and type(err).__module__.startswith("optuna")


def sweeper_pruner() -> Any:
    """The pruner of the sweep this job belongs to (`hydra.sweeper.pruner`), as Optuna's object."""
    import optuna
    from hydra.core.hydra_config import HydraConfig
    from hydra.utils import instantiate

    node = HydraConfig.get().sweeper.get("pruner") if HydraConfig.initialized() else None
    return instantiate(node) if node and node.get("_target_") else optuna.pruners.NopPruner()


class PruningCallback(L.Callback):
    """After each validation epoch: report `val/loss` to the trial (step n: the trial's n-th validation epoch,
    counted over its folds) and raise TrialPruned when the study's pruner says the trial is behind."""

    def __init__(self, cfg: DictConfig):
        import optuna

        from addressee.training.study import open_storage  # SQLite waits on its lock as the sweeper's does

        study = optuna.load_study(study_name=str(cfg.sweep.study), storage=open_storage(str(cfg.sweep.storage)))
        study.pruner = sweeper_pruner()
        trial_id = study._storage.get_trial_id_from_study_id_trial_number(study._study_id, int(cfg.sweep.trial))
        self.trial = optuna.trial.Trial(study, trial_id)

    def on_validation_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        import optuna

        if trainer.sanity_checking or VAL_LOSS not in trainer.callback_metrics:
            return
        value = float(trainer.callback_metrics[VAL_LOSS])
        step = len(self.trial.study._storage.get_trial(self.trial._trial_id).intermediate_values)
        self.trial.report(value, step)
        if self.trial.should_prune():
            raise optuna.TrialPruned(f"trial {self.trial.number} pruned at step {step} ({VAL_LOSS} {value:.4f})")
