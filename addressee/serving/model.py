"""A trained model, loaded from wherever a run left it: its run folder, its MLflow run or a registered
MLflow model. The architecture always comes from the run's own `config.yaml`, never from the caller."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf

from addressee.errors import AddresseeError
from addressee.models import AddresseeNet, build_model
from addressee.models.parts import split_network

MLFLOW_SCHEMES = ("runs:/", "models:/")


@dataclass
class TrainedModel:
    """A network in evaluation mode with the config it was trained with."""

    net: AddresseeNet
    cfg: DictConfig
    source: str  # what it was loaded from, as the caller named it
    folder: Path  # the local folder holding config.yaml and weights.pt

    @property
    def classes(self) -> tuple[str, ...]:
        return self.net.classes

    @property
    def name(self) -> str:
        return f"{self.net.fusion_name} fusion, {self.net.head_name} head"

    @property
    def head(self) -> str:
        return self.net.head_name

    def parts(self):
        """The per-frame encoder and the temporal head a stream calls (PyTorch, sharing `net`'s weights)."""
        return split_network(self.net)


def model_folder(source: str | Path, tracking_uri: str | None = None) -> Path:
    """A run folder as given; `runs:/<id>` and `models:/<name>/<version>` downloaded from MLflow."""
    text = str(source)
    if text.startswith(MLFLOW_SCHEMES):
        from addressee.models.registry import model_folder as download

        return download(text, tracking_uri)
    return Path(source)


def load_model(source: str | Path, tracking_uri: str | None = None) -> TrainedModel:
    """`source` → the trained network (on the CPU, evaluation mode) and its run config.

    A run folder must hold `config.yaml` (the run's resolved config, as train.py writes it) and
    `weights.pt` (the tested weights, `checkpoint.save=true`)."""
    folder = model_folder(source, tracking_uri)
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
    params = OmegaConf.to_container(cfg.fusion.get("params") or {}, resolve=True)
    image_size = OmegaConf.select(cfg, "input.image_size", default=160)
    try:
        net = build_model(cfg.fusion.name, cfg.head.name, image_size=image_size, **params)
    except (ValueError, TypeError) as err:
        raise AddresseeError(config, f"does not describe a network this version builds ({err})") from None
    try:
        state = torch.load(weights, map_location="cpu", weights_only=True)
    except Exception as err:  # a truncated or foreign file: pickle, zip and torch errors alike
        raise AddresseeError(weights, f"is not a readable PyTorch state dict ({type(err).__name__})") from None
    try:
        net.load_state_dict(state)
    except (RuntimeError, TypeError, AttributeError) as err:
        first = str(err).strip().splitlines()
        detail = first[1].strip() if len(first) > 1 else first[0] if first else type(err).__name__
        raise AddresseeError(
            weights, f"does not fit the {cfg.fusion.name} fusion, {cfg.head.name} head of its config.yaml ({detail})"
        ) from None
    return TrainedModel(net.eval(), cfg, str(source), folder)


def untrained_run(
    folder: str | Path, fusion: str, head: str = "three_class", image_size: int = 160, seed: int = 0
) -> Path:
    """A run folder as `train.py` leaves one (`config.yaml` + `weights.pt`) with seeded random weights:
    what latency benchmarks and tests need, where the cost, not the answer, matters."""
    from addressee.config import compose

    cfg = compose([f"fusion={fusion}", f"head={head}", f"input.image_size={image_size}"])
    torch.manual_seed(seed)
    net = build_model(cfg.fusion.name, cfg.head.name, image_size=image_size, **cfg.fusion.params)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    OmegaConf.save(cfg, folder / "config.yaml", resolve=True)
    torch.save(net.state_dict(), folder / "weights.pt")
    return folder
