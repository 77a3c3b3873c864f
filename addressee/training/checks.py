"""What a run checks before it builds anything: every value a user can mistype, each refused in one
sentence naming the key (or file) and what is wrong — before data is built, an MLflow run is created or
an epoch is trained. The list of faults tried, with what the user sees: docs/reliability.md."""

from __future__ import annotations

import tempfile
import urllib.error
import urllib.request
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf

from addressee.errors import AddresseeError, writing
from addressee.models.network import FUSIONS, MIN_IMAGE_SIZE
from addressee.paths import outputs_dir

#: Seconds an MLflow server has to answer its health check before a run refuses to start.
SERVER_TIMEOUT_S = 5.0


def whole(cfg: DictConfig, key: str, minimum: int, what: str) -> int:
    """`cfg[key]` as a whole number ≥ `minimum`, or one line saying why not."""
    value = cfg
    for part in key.split("."):
        value = value.get(part) if value is not None else None
    if isinstance(value, bool) or value is None:
        raise AddresseeError(key, f"must be {what}, not {value!r}")
    try:
        number = int(value)
    except (TypeError, ValueError):
        raise AddresseeError(key, f"must be {what}, not {value!r}") from None
    if number != value and str(number) != str(value):
        raise AddresseeError(key, f"must be {what}, not {value!r}")
    if number < minimum:
        raise AddresseeError(key, f"must be {what}, not {number}")
    return number


def check_config(cfg: DictConfig) -> None:
    """The composed config's values, before anything is built."""
    whole(cfg, "seed", 0, "a whole number ≥ 0")
    whole(cfg, "fold", 0, "a slot index ≥ 0")
    whole(cfg, "data.val_per_class", 0, "a number of sequences ≥ 0")
    whole(cfg, "data.batch_size", 1, "a number of sequences ≥ 1")
    whole(cfg, "data.num_workers", 0, "a number of processes ≥ 0")
    fusion = FUSIONS.get(cfg.fusion.name)
    if fusion is None:
        raise AddresseeError("fusion", f"is {cfg.fusion.name!r}; expected one of {', '.join(FUSIONS)}")
    if "face" in fusion.uses:
        size = whole(cfg, "input.image_size", 1, "a face size in pixels")
        if size < MIN_IMAGE_SIZE:
            raise AddresseeError(
                "input.image_size", f"is {size}: the face CNN's convolutions need at least {MIN_IMAGE_SIZE} pixels"
            )
    for key in ("evaluation.explain", "checkpoint.save", "checkpoint.full_state"):
        value = OmegaConf.select(cfg, key)
        if value is not None and not isinstance(value, bool):
            raise AddresseeError(key, f"must be true or false, not {value!r}")
    epochs = cfg.trainer.get("max_epochs")
    if epochs is not None:
        epochs = whole(cfg, "trainer.max_epochs", -1, "a number of epochs (≥ 1, or -1 for no limit)")
        if epochs == 0:
            raise AddresseeError(
                "trainer.max_epochs", "is 0: the run would test an untrained network; use 1 or more epochs"
            )
    if "ddp" in str(cfg.trainer.get("strategy") or "") and multirun_launcher() in ("basic", "joblib"):
        raise AddresseeError(
            "trainer.strategy",
            "ddp cannot run inside a Hydra multirun (its processes would relaunch the whole sweep): run DDP "
            "jobs one by one, or sweep with a launcher that gives each job its own processes (submitit_slurm)",
        )
    resume = cfg.checkpoint.get("resume_from")
    if resume and not Path(resume).is_file():
        raise AddresseeError(resume, "checkpoint.resume_from: no such file")


def multirun_launcher() -> str | None:
    """The Hydra launcher of the multirun this job is part of ("basic", "joblib", "submitit_slurm", …), or None."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    if not (HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN):
        return None
    return str(HydraConfig.get().runtime.choices.get("hydra/launcher", "basic"))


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


def check_tracking_server(uri: str) -> None:
    """An http(s) MLflow server answers its health check within seconds, or the run does not start."""
    if not uri.startswith(("http://", "https://")):
        return
    try:
        with urllib.request.urlopen(f"{uri.rstrip('/')}/health", timeout=SERVER_TIMEOUT_S) as answer:
            answer.read()
    except urllib.error.HTTPError as err:
        if err.code in (401, 403):  # an authenticating proxy: reachable; MLflow's own client will log in
            return
        raise AddresseeError(uri, f"the MLflow tracking server answered HTTP {err.code} to its health check") from None
    except (TimeoutError, urllib.error.URLError, ConnectionError, OSError) as err:
        reason = getattr(err, "reason", err)
        raise AddresseeError(
            uri,
            f"the MLflow tracking server is not reachable ({reason}); start it, point MLFLOW_TRACKING_URI "
            "elsewhere, or train with logger=none",
        ) from None
