"""One loader for a trained network, wherever its run left it (`AddresseeNet.from_run`): a run folder
(`config.yaml` + `weights.pt`, as train.py writes them), the model its MLflow run logged (`runs:/<run_id>`)
or a registered one (`models:/<name>/<version>`). The architecture always comes from the run's own
`config.yaml`, never from the caller. Serving, export, explanations, the MLflow model and the tests all
load through here."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import torch
from omegaconf import DictConfig, OmegaConf

from addressee.errors import AddresseeError, first_line
from addressee.models.composed import build_composed, describe_model, is_composed
from addressee.models.network import AddresseeNet, build_model

MLFLOW_SCHEMES = ("runs:/", "models:/")


@dataclass(frozen=True)
class TrainedRun:
    """Where a loaded network came from: what the caller named, the local folder and its run config."""

    source: str
    folder: Path
    cfg: DictConfig


def run_folder(source: str | Path, tracking_uri: str | None = None) -> Path:
    """A run folder as given; `runs:/<id>` and `models:/<name>/<version>` downloaded from MLflow."""
    text = str(source)
    if text.startswith(MLFLOW_SCHEMES):
        from addressee.models.registry import model_folder

        return model_folder(text, tracking_uri)
    return Path(source)


def read_run_config(folder: Path, source: str | Path) -> DictConfig:
    """The run's `config.yaml`, checked to describe a network; the folder must hold `weights.pt` too."""
    if not folder.is_dir():
        raise AddresseeError(source, "is not a run folder, a runs:/<run_id> or a models:/<name>/<version>")
    config, weights = folder / "config.yaml", folder / "weights.pt"
    for path, what in ((config, "the run's config"), (weights, "the tested weights")):
        if not path.is_file():
            hint = " (trained with checkpoint.save=false?)" if path is weights else ""
            raise AddresseeError(folder, f"is not a trained run: it has no {path.name} ({what}){hint}")
    try:
        cfg = OmegaConf.load(config)
    except Exception as err:  # OmegaConf raises several YAML and grammar errors
        raise AddresseeError(config, f"is not a readable YAML config ({err})") from None
    missing = [key for key in ("fusion.name", "head.name") if OmegaConf.select(cfg, key) is None]
    if not isinstance(cfg, DictConfig) or missing:
        raise AddresseeError(config, f"is not a training run's config: it lacks {', '.join(missing) or 'keys'}")
    return cfg


def network_for(cfg: DictConfig, where: str | Path | None = None) -> AddresseeNet:
    """The (untrained) network a run config describes: the 2023 one, or a composed model (conf/model)."""
    if is_composed(cfg):
        try:
            return build_composed(cfg.model, cfg.head.name, cfg.input)
        except AddresseeError as err:
            raise AddresseeError(where, f"does not describe a network this version builds ({err})") from None
    params = cast(dict[str, Any], OmegaConf.to_container(cfg.fusion.get("params") or {}, resolve=True))
    image_size = OmegaConf.select(cfg, "input.image_size", default=160)
    try:
        return build_model(cfg.fusion.name, cfg.head.name, image_size=image_size, **params)
    except (ValueError, TypeError) as err:
        raise AddresseeError(where, f"does not describe a network this version builds ({err})") from None


def from_run(source: str | Path, tracking_uri: str | None = None) -> AddresseeNet:
    """`source` → the trained network, on the CPU in evaluation mode, with `net.run` saying where it
    came from (`TrainedRun`: source, folder, config). `tracking_uri`: the store for runs:/ and models:/."""
    folder = run_folder(source, tracking_uri)
    cfg = read_run_config(folder, source)
    net = network_for(cfg, folder / "config.yaml")
    weights = folder / "weights.pt"
    try:
        state = torch.load(weights, map_location="cpu", weights_only=True)
    except Exception as err:  # a truncated or foreign file: pickle, zip and torch errors alike
        raise AddresseeError(weights, f"is not a readable PyTorch state dict ({type(err).__name__})") from None
    try:
        net.load_state_dict(state)
    except (RuntimeError, TypeError, AttributeError) as err:
        lines = str(err).strip().splitlines()
        detail = lines[1].strip() if len(lines) > 1 else first_line(err)
        raise AddresseeError(weights, f"does not fit the {describe_model(cfg)} of its config.yaml ({detail})") from None
    net.run = TrainedRun(str(source), folder, cfg)
    return net.eval()


def untrained_run(
    folder: str | Path,
    fusion: str = "intermediate",
    head: str = "three_class",
    image_size: int = 160,
    seed: int = 0,
    model: str | None = None,
) -> Path:
    """A run folder as `train.py` leaves one (`config.yaml` + `weights.pt`) with seeded random weights:
    what latency benchmarks and tests need, where the cost, not the answer, matters. `model`: a composed
    model preset (conf/model, e.g. "xae") instead of the 2023 model with `fusion` and `image_size`."""
    from addressee.config import compose

    if model is not None:
        cfg = compose([f"model={model}", f"head={head}"])
    else:
        cfg = compose([f"fusion={fusion}", f"head={head}", f"input.image_size={image_size}"])
    torch.manual_seed(seed)
    net = network_for(cfg)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    OmegaConf.save(cfg, folder / "config.yaml", resolve=True)
    torch.save(net.state_dict(), folder / "weights.pt")
    return folder
