"""One training run, end to end: what `python train.py` does with its composed config.

datamodule → LightningModule → Trainer (callbacks, logger) → fit → test → scores, artifacts, a results
table. Every piece is built from its config group (`build`); nothing is hidden.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import lightning as L
import torch
from omegaconf import DictConfig, OmegaConf

from addressee import tracking
from addressee.errors import AddresseeError, writing
from addressee.files import atomic_file
from addressee.models.assembly import describe_model, model_name
from addressee.models.module import VAL_LOSS
from addressee.tracking import check_server, git_commit, opening_store, resolve_uri, view
from addressee.training.build import (
    build_callbacks,
    build_datamodule,
    build_logger,
    build_module,
    build_trainer,
    is_mlflow,
    is_primary,
    native_precision,
    tested_weights,
)
from addressee.training.checks import check_config, check_resume
from addressee.training.journal import write_run_record
from addressee.training.multirun import in_multirun
from addressee.training.results import describe, log_results, print_results, run_params
from addressee.training.signals import record_failure, stopped_by_signals
from addressee.training.sweeps import sweep_membership
from addressee.training.trial import trial_tags


def output_dir(cfg: DictConfig) -> Path:
    if cfg.output_dir:
        return Path(cfg.output_dir)
    from hydra.core.hydra_config import HydraConfig

    return Path(HydraConfig.get().runtime.output_dir)


def train(cfg: DictConfig) -> dict[str, float]:
    """Train and test one (fusion, head, fold); returns the test scores plus `val/loss`.

    In a named sweep (`sweep.name`), a config that already FINISHED under the sweep's parent run is not
    trained again: its logged metrics are returned. A run that raises is marked FAILED in MLflow."""
    check_config(cfg)
    native_precision(cfg)
    with tracking.bounded_retries():
        return _logged(cfg)


def _logged(cfg: DictConfig) -> dict[str, float]:
    """`train` with its MLflow run: created first, marked FAILED or KILLED if the run does not finish."""
    if not is_primary():  # a DDP worker trains and tests its share; rank 0 logs, writes and prints
        return _train(cfg, False, "", primary=False)
    uri = resolve_uri(cfg.logger.tracking_uri) if is_mlflow(cfg) else ""
    check_server(uri, "start it, point MLFLOW_TRACKING_URI elsewhere, or train with logger=none")
    with opening_store(uri):
        sweep_tags, done = sweep_membership(cfg)
        if done is not None:
            print(
                f"skipped: this config already finished in sweep {cfg.sweep.name} as MLflow run {done['skipped_run']}"
            )
            return done
        commit = git_commit()
        tags = {
            "model": str(cfg.model.name),
            "fusion": model_name(cfg),
            "head": cfg.head.name,
            "fold": str(cfg.fold),
            "seed": str(cfg.seed),
            "data": cfg.data.name,
        }
        if uri:
            tracking.prepare_store(uri, cfg.logger.experiment_name, cfg.logger.artifact_location)
        tags.update({"git_commit": commit, **sweep_tags, **trial_tags(cfg), tracking.NOTE_TAG: describe(cfg)})
        logger = build_logger(cfg, tags)
        run_id = logger.run_id if logger else None  # creates the run now: a failure below is recorded against it
    with stopped_by_signals() as stopped:
        try:
            return _train(cfg, logger, commit)
        except BaseException as caught:
            record_failure(logger, run_id, caught, stopped, sweep_tags)
            raise


def _train(cfg: DictConfig, logger, commit: str, primary: bool = True) -> dict[str, float]:
    start = time.perf_counter()
    out = output_dir(cfg)
    with writing(out):
        out.mkdir(parents=True, exist_ok=True)
    L.seed_everything(cfg.seed, workers=True, verbose=False)
    datamodule = build_datamodule(cfg)
    module = build_module(cfg)
    if cfg.checkpoint.resume_from:
        check_resume(cfg.checkpoint.resume_from, module, describe_model(cfg))
    callbacks, evaluation = build_callbacks(cfg, out)
    trainer = build_trainer(cfg, callbacks, logger, out)
    if primary:
        OmegaConf.save(cfg, out / "config.yaml", resolve=True)
    if logger:
        logger.keep_journal(out)
        params = run_params(cfg, module.n_params, commit)
        write_run_record(out, logger.run_id, logger.experiment.tracking_uri, logger.experiment_id, logger.tags, params)
        logger.log_hyperparams(params)

    trainer.fit(module, datamodule=datamodule, ckpt_path=cfg.checkpoint.resume_from)
    val_loss = float(trainer.callback_metrics.get(VAL_LOSS, float("nan")))  # the last epoch's; test() resets them
    trainer.test(module, datamodule=datamodule, ckpt_path=tested_weights(callbacks), verbose=False)

    artifacts = [*evaluation.artifacts, out / "config.yaml"]
    model = None
    if cfg.checkpoint.save and primary:
        weights = out / "weights.pt"  # the tested weights, network only (load with build_model + load_state_dict)
        with atomic_file(weights) as tmp:
            torch.save(module.net.state_dict(), tmp)
        if logger and log_model_wanted(cfg):
            from addressee.models.mlflow_model import log_model

            logged = []
            net, run_id = module.net, logger.run_id
            logger.attempt("the model", lambda: logged.append(log_model(logger.experiment, run_id, out, net)))
            model = logged[0] if logged else None
    scores = {**evaluation.scores, VAL_LOSS: val_loss, "epochs": float(trainer.current_epoch)}
    if cfg.evaluation.explain and primary:
        explain_tested(cfg, module.net, out, logger)
    scores["seconds"] = time.perf_counter() - start
    if logger:
        log_results(logger, artifacts, scores["seconds"])
    if primary:
        link = view.ui_link(logger.experiment_id, logger.experiment.tracking_uri) if logger else ""
        print_results(cfg, scores, module.net.classes, out, link)
    if logger and logger.summary(out):
        print(logger.summary(out), file=sys.stderr)
    if model:
        run_id = logger.run_id
        register = f"python -m addressee.tracking register --run {run_id} --name NAME"
        print(f"  MLflow model: {model} of run {run_id}  (register: {register})")
    return scores


def explain_tested(cfg: DictConfig, net, out: Path, logger) -> None:
    """`evaluation.explain=true`: the explanations of `python -m addressee.explain` for the tested weights,
    into <run>/explain and logged to this run (docs/explain.md); `evaluation.explain_args` are its options."""
    from addressee.evaluation.explanations import explain_network, log_to_mlflow

    metrics = explain_network(net.eval(), cfg, cfg.evaluation.explain_args, out / "explain", net.title)["metrics"]
    if logger:
        uri = logger.experiment.tracking_uri
        logger.attempt("the explanations", lambda: log_to_mlflow(uri, logger.run_id, out / "explain", metrics))


def log_model_wanted(cfg: DictConfig) -> bool:
    """`checkpoint.log_model`: true, false, or auto — on for a single run, off in a multirun or a named
    sweep, where every run would store its weights (≈ 350 MB with a face encoder) a second time. Only
    with `checkpoint.save` and the MLflow logger."""
    option = cfg.checkpoint.log_model
    if option not in ("auto", True, False):
        raise AddresseeError("checkpoint.log_model", f"must be auto, true or false, not {option!r}")
    if not (cfg.checkpoint.save and is_mlflow(cfg)):
        return False
    return not in_sweep(cfg) if option == "auto" else option


def in_sweep(cfg: DictConfig) -> bool:
    """Whether this run is one of many: a named sweep, or a job of a Hydra multirun (`-m`)."""
    return bool(cfg.sweep.name) or in_multirun()
