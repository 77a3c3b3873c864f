"""What a run checks before it builds anything: every value a user can mistype, each refused in one
sentence naming the key (or file) and what is wrong — before data is built, an MLflow run is created or
an epoch is trained. Each key's type and range is its schema's (addressee/schemas, docs/configuration.md);
the rest is here. The list of faults tried, with what the user sees: docs/reliability.md."""

from __future__ import annotations

import tempfile
from pathlib import Path

import torch
from omegaconf import DictConfig

from addressee.errors import AddresseeError, writing
from addressee.models.assembly import build_network
from addressee.paths import outputs_dir
from addressee.schemas import check
from addressee.training.multirun import multirun_launcher


def check_config(cfg: DictConfig) -> None:
    """The composed config, before anything is built: its schema (every key's type and range,
    addressee/schemas), then what needs the network's code, Hydra's state or a file."""
    check("train", cfg)
    build_network(cfg, check_only=True)  # a part's arguments are its class's to check: built on the meta device
    if "ddp" in str(cfg.trainer.get("strategy") or "") and multirun_launcher() in ("basic", "joblib"):
        raise AddresseeError(
            "trainer.strategy",
            "ddp cannot run inside a Hydra multirun (its processes would relaunch the whole sweep): run DDP "
            "jobs one by one, or sweep with a launcher that gives each job its own processes (submitit_slurm)",
        )
    resume = cfg.checkpoint.resume_from
    if resume and not Path(resume).is_file():
        raise AddresseeError(resume, "checkpoint.resume_from: no such file")


def check_resume(path: str | Path, module: torch.nn.Module, name: str) -> None:
    """A checkpoint to resume from is a full-state Lightning checkpoint of this very network."""
    try:
        checkpoint = torch.load(path, map_location="cpu", weights_only=False, mmap=True)
    except Exception as err:  # a truncated or foreign file: pickle, zip and torch errors alike
        raise AddresseeError(path, f"is not a readable checkpoint ({type(err).__name__})") from None
    if not isinstance(checkpoint, dict) or "state_dict" not in checkpoint:
        is_weights = isinstance(checkpoint, dict) and all(isinstance(v, torch.Tensor) for v in checkpoint.values())
        what = "network weights only (a weights.pt)" if is_weights else "not a Lightning checkpoint"
        raise AddresseeError(
            path,
            f"is {what}: resuming needs a full-state checkpoint, checkpoints/last.ckpt of a run trained "
            "with checkpoint.full_state=true",
        )
    ours = module.state_dict()
    theirs = checkpoint["state_dict"]
    differ = [k for k in ours if k not in theirs or tuple(theirs[k].shape) != tuple(ours[k].shape)]
    extra = [k for k in theirs if k not in ours]
    if differ or extra:
        first = differ[0] if differ else extra[0]
        raise AddresseeError(
            path,
            f"was saved by another network: {len(differ) + len(extra)} tensors do not fit this {name} (first: {first})",
        )


def check_outputs_dir() -> None:
    """The outputs folder (`$ADDRESSEE_OUTPUTS`, default outputs/) can be made and written, before Hydra
    makes a run folder in it."""
    root = outputs_dir()
    with writing(root):
        root.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=root).close()
