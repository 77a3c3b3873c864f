"""One training run, end to end: what `python train.py` does with its composed config.

data module → network → LightningModule → Trainer (stopping, checkpoints, MLflow) → fit → test →
scores, artifacts, a results table. Everything here is chosen by the config; nothing is hidden.
"""

from __future__ import annotations

import os
import subprocess
import time
from pathlib import Path

import lightning as L
import torch
from hydra.utils import instantiate
from lightning.pytorch.callbacks import ModelCheckpoint
from omegaconf import DictConfig, OmegaConf

from addressee.config import datamodule_kwargs
from addressee.data.datamodule import AddresseeDataModule
from addressee.errors import AddresseeError
from addressee.evaluation.callback import TestEvaluation
from addressee.models import build_model
from addressee.models.module import AddresseeModule, PaperEarlyStopping
from addressee.paths import PROJECT_DIR


def git_commit() -> str:
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=PROJECT_DIR, capture_output=True, text=True, check=True)
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=PROJECT_DIR,
            capture_output=True,
            text=True,
            check=True,
        )
        return sha.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def flatten(config: dict, prefix: str = "") -> dict[str, object]:
    out: dict[str, object] = {}
    for key, value in config.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten(value, f"{name}."))
        else:
            out[name] = value
    return out


def output_dir(cfg: DictConfig) -> Path:
    if cfg.get("output_dir"):
        return Path(cfg.output_dir)
    from hydra.core.hydra_config import HydraConfig

    return Path(HydraConfig.get().runtime.output_dir)


def tracking_uri(cfg: DictConfig) -> str:
    """SPEC §10: `MLFLOW_TRACKING_URI` when set, else the config (default: SQLite under outputs/)."""
    uri = os.environ.get("MLFLOW_TRACKING_URI") or cfg.logger.tracking_uri
    if uri.startswith("sqlite:///"):
        Path(uri.removeprefix("sqlite:///")).parent.mkdir(parents=True, exist_ok=True)
    return uri


def build_logger(cfg: DictConfig, commit: str, sweep_tags: dict[str, str]):
    if cfg.logger.kind == "none":
        return False
    if cfg.logger.kind != "mlflow":
        raise AddresseeError("logger.kind", f"unknown logger {cfg.logger.kind!r}; expected 'mlflow' or 'none'")
    from lightning.pytorch.loggers import MLFlowLogger

    return MLFlowLogger(
        experiment_name=cfg.logger.experiment,
        run_name=cfg.logger.run_name,
        tracking_uri=tracking_uri(cfg),
        artifact_location=cfg.logger.artifact_location,
        tags={
            "fusion": cfg.fusion.name,
            "head": cfg.head.name,
            "fold": str(cfg.fold),
            "data": cfg.data.name,
            "git_commit": commit,
            **sweep_tags,
            **(cfg.logger.get("tags") or {}),
        },
    )


def sweep_membership(cfg: DictConfig) -> tuple[dict[str, str], dict[str, float] | None]:
    """For a run of a named sweep: the tags that make it a child of the sweep's parent run, and — when a
    run with the same config already FINISHED there — that run's metrics (the job is then skipped)."""
    name = cfg.get("sweep", {}).get("name")
    if not name or cfg.logger.kind != "mlflow":
        return {}, None
    from addressee import sweeps

    client, exp_id = sweeps.client_for(cfg)
    found = sweeps.find_parent(client, exp_id, name)  # made by SweepCallback in a multirun
    parent = found.info.run_id if found else sweeps.create_parent(client, exp_id, name, None)
    digest = sweeps.config_hash(cfg)
    if cfg.sweep.skip_finished:
        twin = sweeps.finished_twin(client, exp_id, parent, digest)
        if twin is not None:
            return {}, {**twin.data.metrics, "skipped_run": twin.info.run_id}
    if sweeps.supersede_stale(client, exp_id, parent, digest):
        print(f"an earlier attempt of this config under sweep {name} never ended: marked KILLED")
    tags = {sweeps.PARENT_TAG: parent, sweeps.SWEEP_TAG: name, sweeps.ROLE_TAG: "run", sweeps.HASH_TAG: digest}
    return tags, None


def build_callbacks(cfg: DictConfig, out: Path) -> tuple[list[L.Callback], TestEvaluation]:
    callbacks: list[L.Callback] = []
    rule = cfg.stopping.rule
    if rule == "paper":
        callbacks.append(PaperEarlyStopping(patience=cfg.stopping.patience))
    elif rule == "lightning":
        from lightning.pytorch.callbacks import EarlyStopping

        callbacks.append(EarlyStopping(monitor="val/loss", mode="min", patience=cfg.stopping.patience))
    elif rule != "none":
        raise AddresseeError("stopping.rule", f"unknown rule {rule!r}; expected 'paper', 'lightning' or 'none'")
    if cfg.checkpoint.test_weights == "best":
        # weights only: this network has 88 M parameters, optimiser state would triple the file
        callbacks.append(
            ModelCheckpoint(out / "checkpoints", "best", monitor="val/loss", mode="min", save_weights_only=True)
        )
    elif cfg.checkpoint.test_weights != "last":
        raise AddresseeError(
            "checkpoint.test_weights", f"is {cfg.checkpoint.test_weights!r}; expected 'last' or 'best'"
        )
    if cfg.checkpoint.full_state:  # to resume: model, optimisers, schedulers, callbacks, every epoch
        callbacks.append(ModelCheckpoint(out / "checkpoints", "last-full", save_top_k=0, save_last=True))
    evaluation = TestEvaluation(out)
    callbacks.append(evaluation)
    return callbacks, evaluation


def train(cfg: DictConfig) -> dict[str, float]:
    """Train and test one (fusion, head, fold); returns the test scores plus `val/loss`.

    In a named sweep (`sweep.name`), a config that already FINISHED under the sweep's parent run is not
    trained again: its logged metrics are returned. A run that raises is marked FAILED in MLflow."""
    sweep_tags, done = sweep_membership(cfg)
    if done is not None:
        print(f"skipped: this config already finished in sweep {cfg.sweep.name} as MLflow run {done['skipped_run']}")
        return done
    commit = git_commit()
    logger = build_logger(cfg, commit, sweep_tags)
    if not logger:
        return _train(cfg, logger, commit)
    run_id = logger.run_id  # creates the run now, so that a failure below is recorded against it
    try:
        return _train(cfg, logger, commit)
    except BaseException as err:
        status = "KILLED" if isinstance(err, KeyboardInterrupt) else "FAILED"
        logger.experiment.set_tag(run_id, "error", f"{type(err).__name__}: {err}"[:4000])
        logger.experiment.set_terminated(run_id, status=status)
        raise


def _train(cfg: DictConfig, logger, commit: str) -> dict[str, float]:
    start = time.perf_counter()
    out = output_dir(cfg)
    out.mkdir(parents=True, exist_ok=True)
    L.seed_everything(cfg.seed, workers=True, verbose=False)

    datamodule = AddresseeDataModule(**datamodule_kwargs(cfg.data))
    net = build_model(cfg.fusion.name, cfg.head.name, image_size=cfg.data.image_size, **cfg.fusion.params)
    datamodule.needs_faces = net.face_encoder is not None
    module = AddresseeModule(
        net, instantiate(cfg.optim.face), instantiate(cfg.optim.other), instantiate(cfg.optim.scheduler)
    )
    callbacks, evaluation = build_callbacks(cfg, out)
    # Only the checkpoints asked for: Lightning's default one would store 88 M parameters plus
    # optimiser state (≈ 700 MB) every run.
    checkpointing = any(isinstance(c, ModelCheckpoint) for c in callbacks)
    trainer = L.Trainer(
        **OmegaConf.to_container(cfg.trainer, resolve=True),
        callbacks=callbacks,
        logger=logger,
        default_root_dir=out,
        enable_checkpointing=checkpointing,
    )
    resolved = OmegaConf.to_container(cfg, resolve=True)
    OmegaConf.save(cfg, out / "config.yaml", resolve=True)
    if logger:
        params = {
            "fusion": cfg.fusion.name,
            "head": cfg.head.name,
            "fold": cfg.fold,
            "seed": cfg.seed,
            "data": cfg.data.name,
            "n_params": module.n_params,
            "git_commit": commit,
        }
        params.update({k: v for k, v in flatten(resolved).items() if k not in params})
        logger.log_hyperparams(params)

    trainer.fit(module, datamodule=datamodule, ckpt_path=cfg.checkpoint.resume_from)
    val_loss = float(trainer.callback_metrics.get("val/loss", float("nan")))  # the last epoch's; test() resets them
    tested = "best" if cfg.checkpoint.test_weights == "best" else None
    trainer.test(module, datamodule=datamodule, ckpt_path=tested, verbose=False)  # our table comes below

    artifacts = [*evaluation.artifacts, out / "config.yaml"]
    if cfg.checkpoint.save:
        weights = out / "weights.pt"  # the tested weights, network only (load with build_model + load_state_dict)
        torch.save(module.net.state_dict(), weights)
    scores = dict(evaluation.scores)
    scores["val/loss"] = val_loss
    scores["epochs"] = float(trainer.current_epoch)
    scores["seconds"] = time.perf_counter() - start
    if logger:
        run_id = logger.run_id
        for path in artifacts:
            logger.experiment.log_artifact(run_id, str(path))
        size = sum(p.stat().st_size for p in artifacts)
        logger.log_metrics({"artifacts/bytes": float(size), "time/seconds": scores["seconds"]})
        logger.experiment.set_tag(run_id, "artifacts_bytes", str(size))
        logger.finalize("success")
    print_results(cfg, scores, module.net.classes, out, bool(logger))
    return scores


def print_results(cfg: DictConfig, scores: dict[str, float], classes: tuple[str, ...], out: Path, logged: bool) -> None:
    print()
    print(
        f"results — {cfg.fusion.name} fusion, {cfg.head.name} head, fold {cfg.fold}, data {cfg.data.name} "
        f"({scores['epochs']:.0f} epochs, {scores['seconds']:.0f} s)"
    )
    print(f"  {'weighted F1':<24}{'sequences':>10}{'utterances':>12}{'first seq.':>12}")
    print(
        f"  {'':<24}{scores['test/sequence/f1_weighted']:>10.3f}{scores['test/utterance/f1_weighted']:>12.3f}"
        f"{scores['test/first/f1_weighted']:>12.3f}"
    )
    print(f"  {'per class (sequences)':<24}{'precision':>10}{'recall':>12}{'F1':>12}")
    for name in classes:
        p, r, f = (scores[f"test/sequence/{name}/{m}"] for m in ("precision", "recall", "f1"))
        print(f"  {name:<24}{p:>10.3f}{r:>12.3f}{f:>12.3f}")
    buckets = [
        f"{b} {scores[f'test/incremental/{b}/f1_weighted']:.3f}"
        for b in ("0.8s", "1.6s", "2.4s", "over2.4s")
        if f"test/incremental/{b}/f1_weighted" in scores
    ]
    print(f"  incremental weighted F1: {', '.join(buckets)}")
    print(f"  artifacts: {out}")
    if logged:
        print("  open the MLflow UI:  make ui   (then http://127.0.0.1:5000)")
