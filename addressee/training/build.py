"""The pieces of a run, each built from its config group with `hydra.utils.instantiate`: the datamodule
(conf/data), the network and its LightningModule (conf/model: its parts and optimiser groups), the
callbacks (conf/callbacks), the logger (conf/logger) and the Trainer (conf/trainer). `train.py`, the
benchmarks and the tests all build from here, so none of them re-implements a training step."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, cast

import lightning as L
import torch
from hydra.utils import get_class, instantiate
from lightning.pytorch.callbacks import ModelCheckpoint
from lightning.pytorch.loggers import MLFlowLogger
from omegaconf import DictConfig, OmegaConf, open_dict

from addressee.data.datamodule import AddresseeDataModule
from addressee.errors import AddresseeError
from addressee.evaluation.callback import TestEvaluation
from addressee.models.assembly import build_network
from addressee.models.module import AddresseeModule, OptimizerGroup
from addressee.tracking import resolve_uri
from addressee.training.memory import KeptMemory
from addressee.training.quiet import quiet_third_party
from addressee.training.trial import PruningCallback, is_trial


def build_datamodule(cfg: DictConfig, quiet: bool = False) -> AddresseeDataModule:
    """conf/data → the datamodule of fold `cfg.fold`. With several processes each loads its share of the
    global batch `data.batch_size`, so that a step sees the paper's 10 sequences however many there are."""
    n = processes(cfg)
    batch = int(cfg.data.batch_size)
    if batch % n:
        raise AddresseeError(
            "data.batch_size",
            f"is {batch}, which does not split over {n} processes: the global batch is kept, so use a number of "
            "processes that divides it, or a batch size that is a multiple of it",
        )
    return instantiate(cfg.data, _convert_="all", quiet=quiet, batch_size=batch // n)


def processes(cfg: DictConfig) -> int:
    """How many training processes the Trainer config starts (1 without a DDP strategy)."""
    trainer = cfg.trainer  # strategy and num_nodes are Lightning's to default: absent unless set
    if "ddp" not in str(trainer.get("strategy") or ""):
        return 1
    devices, nodes = trainer.devices, int(trainer.get("num_nodes") or 1)
    if isinstance(devices, int) and not isinstance(devices, bool) and devices > 0:
        return devices * nodes
    if OmegaConf.is_list(devices) or isinstance(devices, list):
        return len(devices) * nodes
    raise AddresseeError("trainer.devices", f"must be a number of devices with a DDP strategy, not {devices!r}")


def is_primary() -> bool:
    """Whether this is the process that logs and writes (global rank 0): a DDP worker Lightning started, or
    one torchrun or SLURM started, is not."""
    return all(os.environ.get(name, "0") == "0" for name in ("RANK", "LOCAL_RANK", "NODE_RANK", "GROUP_RANK"))


def build_module(cfg: DictConfig) -> AddresseeModule:
    """conf/model → the network (its five parts, models/assembly.py) and its LightningModule: one optimiser
    per group of `model.optimizers` (the parts it names; `parts: null` takes every other parameter), each
    with its scheduler, and `model.frozen` left out of all of them."""
    net = build_network(cfg)
    if cfg.trainer.channels_last:
        net.use_channels_last()
    groups = [
        OptimizerGroup(
            str(name),
            tuple(group.parts) if group.parts is not None else None,
            instantiate(group.optimizer),
            instantiate(group.scheduler) if group.get("scheduler") else None,
        )
        for name, group in cfg.model.optimizers.items()
    ]
    return AddresseeModule(net, groups, net.input_transform(), list(cfg.model.get("frozen") or []))


def build_callbacks(cfg: DictConfig, out: Path) -> tuple[list[L.Callback], TestEvaluation]:
    """conf/callbacks (stopping rule, the checkpoint whose weights are tested), the resumable full-state
    checkpoint when `checkpoint.full_state`, and the test evaluation that writes into `out`."""
    callbacks: list[L.Callback] = []
    for node in cfg.callbacks.values():
        if node and "_target_" in node:  # `none` / `last` are empty: no callback
            checkpoint = issubclass(get_class(node._target_), ModelCheckpoint)
            callbacks.append(instantiate(node, **({"dirpath": out / "checkpoints"} if checkpoint else {})))
    if cfg.checkpoint.full_state:  # to resume: model, optimisers, schedulers, callbacks, every epoch
        callbacks.append(ModelCheckpoint(out / "checkpoints", "last-full", save_top_k=0, save_last=True))
    if is_trial(cfg):  # one trial of an Optuna study: reports val/loss each epoch, may be pruned
        callbacks.append(PruningCallback(cfg))
    evaluation = TestEvaluation(out)
    callbacks.append(evaluation)
    return callbacks, evaluation


def tested_weights(callbacks: list[L.Callback]) -> str | None:
    """What `trainer.test` gets as `ckpt_path`: "best" when a checkpoint callback monitors a metric
    (callbacks/checkpoint=best), else None — the weights of the last epoch (method §7)."""
    monitored = [c for c in callbacks if isinstance(c, ModelCheckpoint) and c.monitor]
    return "best" if monitored else None


def build_logger(cfg: DictConfig, tags: dict[str, str]):
    """conf/logger → the Lightning logger (False for `logger=none`), with `tags` added to the configured
    ones and the tracking URI resolved once (`MLFLOW_TRACKING_URI` wins, method §10)."""
    if not cfg.logger or "_target_" not in cfg.logger:
        return False
    extra: dict = {"tags": {**tags, **cfg.logger.tags}}
    if "tracking_uri" in cfg.logger:
        extra["tracking_uri"] = resolve_uri(cfg.logger.tracking_uri)
    return instantiate(cfg.logger, **extra)


def build_trainer(cfg: DictConfig, callbacks: list[L.Callback], logger, out: Path) -> L.Trainer:
    """conf/trainer → the Trainer. Only the checkpoints asked for: Lightning's default one would store
    88 M parameters plus optimiser state (≈ 700 MB) every run."""
    quiet_third_party()  # Lightning's advertisements and its own deprecation warning (quiet.py)
    checkpointing = any(isinstance(c, ModelCheckpoint) for c in callbacks)
    arguments = cast(dict[str, Any], OmegaConf.to_container(cfg.trainer, resolve=True))
    arguments.pop("channels_last", None)  # the face CNN's memory format (build_module), not a Trainer argument
    arguments.pop("bf16_where_native", None)  # applied to the config by native_precision
    if arguments.pop("keep_freed_memory", False):  # the process's allocator, not a Trainer argument
        callbacks = [*callbacks, KeptMemory()]
    # torch's own switch, which Lightning's `deterministic` leaves on: every new tensor filled with NaN
    # first, a debugging aid for kernels that read memory they never wrote (docs/training.md). The module
    # holds it as a property of its own class, which torch's stubs do not show.
    fill = bool(arguments.pop("fill_uninitialized_memory", True))
    torch.utils.deterministic.fill_uninitialized_memory = fill  # type: ignore[attr-defined]
    return L.Trainer(
        **arguments,
        callbacks=callbacks,
        logger=logger,
        default_root_dir=out,
        enable_checkpointing=checkpointing,
    )


def has_fast_bf16() -> bool:
    """Whether this CPU multiplies bf16 matrices at speed: oneDNN's bf16 kernels need AVX-512 (AMX or
    AVX512-BF16 do it natively); without it torch falls back to a scalar kernel, hundreds of times slower
    than fp32 for some products (docs/training.md#the-cpu-fast-path)."""
    return bool(torch.cpu._is_avx512_supported() or torch.cpu._is_avx512_bf16_supported())


def native_precision(cfg: DictConfig) -> None:
    """`trainer.bf16_where_native` (trainer=cpu_fast): a bf16 precision on a CPU run becomes 32-true where the
    CPU has no fast bf16 (`has_fast_bf16`), in the config itself — the saved config, the logged params and
    a sweep's config hash say what ran — with one line saying so."""
    trainer = cfg.trainer
    if not trainer.get("bf16_where_native") or "bf16" not in str(trainer.precision) or trainer.accelerator != "cpu":
        return
    if has_fast_bf16():
        return
    print(f"trainer.precision: {trainer.precision} → 32-true: this CPU has no fast bf16 matrix products (no AVX-512)")
    with open_dict(cfg):
        trainer.precision = "32-true"


def is_mlflow(cfg: DictConfig) -> bool:
    """Whether the configured logger is MLflow (sweeps keep their parent/child bookkeeping there)."""
    target = cfg.logger.get("_target_") if cfg.logger else None  # logger=none has no _target_
    return target is not None and issubclass(get_class(target), MLFlowLogger)
