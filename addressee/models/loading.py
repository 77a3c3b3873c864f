"""One loader for a trained network, wherever it is: `load_network(source)` takes a run folder
(`config.yaml` + `weights.pt`, as train.py writes them), the model its MLflow run logged (`runs:/<run_id>`),
a registered one (`models:/<name>/<version>`) or a folder of the XAE code's saved sub-networks (imported
on the fly, as `python -m addressee.models import-xae` would). The architecture always comes from the
run's own `config.yaml`, never from the caller. Serving, export, explanations, the MLflow model, the
benchmarks and the tests all load through here."""

from __future__ import annotations

from pathlib import Path
from typing import Any, cast

import torch
from omegaconf import DictConfig, OmegaConf, open_dict

from addressee.errors import AddresseeError, first_line
from addressee.models import xae_checkpoints
from addressee.models.assembly import PARTS, build_network, describe_model, paper_setting
from addressee.models.network import AddresseeNet
from addressee.models.protocol import TrainedRun

MLFLOW_SCHEMES = ("runs:/", "models:/")
#: State-dict prefixes of the 2023 networks as versions before the part-built network saved them → today's.
LEGACY_KEYS = (("head.1.", "head.out."), ("fusion.face.", "fusion.temporal.face."),
               ("fusion.pose.", "fusion.temporal.pose."), ("fusion.merge.", "fusion.temporal.merge."))  # fmt: skip
#: Classes a run config of an earlier version names where they no longer are → where they are now.
MOVED_TARGETS = {"addressee.models.augment.FaceTransform50": "addressee.models.transform50.FaceTransform50"}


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
    missing = [key for key in ("model.name", "head.name") if OmegaConf.select(cfg, key) is None]
    if not isinstance(cfg, DictConfig) or missing:
        raise AddresseeError(config, f"is not a training run's config: it lacks {', '.join(missing) or 'keys'}")
    return upgraded(cfg, config)


def upgraded(cfg: DictConfig, where: Path) -> DictConfig:
    """A run config as earlier versions wrote it → today's. A 2023 run (`fusion.name` and `fusion.params`,
    no parts) gets the parts those settings pick; a composed model's run loses the `fusion` and `optim`
    it carried unused; a class that moved is named where it is now."""
    target = OmegaConf.select(cfg, "input._target_")
    with open_dict(cfg):
        if target in MOVED_TARGETS:
            cfg.input._target_ = MOVED_TARGETS[target]
        if not any(part in cfg.model for part in PARTS):
            return legacy_config(cfg, where)
        if cfg.model.name != "paper2023":
            cfg.pop("fusion", None)
            cfg.pop("optim", None)
    return cfg


def legacy_config(cfg: DictConfig, where: Path) -> DictConfig:
    """A 2023 run's config as versions before the part-built network wrote it → today's."""
    from addressee.config import compose

    name = OmegaConf.select(cfg, "fusion.name")
    if name is None:
        raise AddresseeError(where, "is not a training run's config: it has neither model parts nor fusion.name")
    params = cast(dict[str, Any], OmegaConf.to_container(cfg.fusion.get("params") or {}, resolve=True))
    image_size = OmegaConf.select(cfg, "input.image_size", default=160)
    settings = [paper_setting(name, value) for name, value in params.items()]
    try:
        today = compose([f"fusion={name}", f"head={cfg.head.name}", f"input.image_size={image_size}", *settings])
    except AddresseeError as err:
        raise AddresseeError(where, f"does not describe a network this version builds ({err})") from None
    with open_dict(cfg):
        cfg.model, cfg.input, cfg.fusion = today.model, today.input, {"name": name}
    return cfg


def network_for(cfg: DictConfig, where: str | Path | None = None) -> AddresseeNet:
    """The (untrained) network a run config describes; a config this version cannot build → one line."""
    try:
        return build_network(cfg)
    except AddresseeError as err:
        raise AddresseeError(where, f"does not describe a network this version builds ({err})") from None


def load_network(
    source: str | Path, tracking_uri: str | None = None, variant: str = "xae", fresh_merge: bool = False
) -> AddresseeNet:
    """`source` → the trained network, on the CPU in evaluation mode, with `net.run` saying where it
    came from (`TrainedRun`: source, folder, config). `tracking_uri`: the store for runs:/ and models:/.
    A folder of the XAE code's files is read as the model preset `variant` (`fresh_merge`: the modality
    attention left as initialised, as that code's statistics scored XAE; docs/models.md)."""
    folder = run_folder(source, tracking_uri)
    if xae_checkpoints.is_checkpoint_folder(folder):
        cfg = xae_checkpoints.model_config(variant)
        net = network_for(cfg, folder)
        net.load_state_dict(xae_checkpoints.read_state(folder, cfg, net, fresh_merge))
        net.run = TrainedRun(str(source), folder, cfg)
        return net.eval()
    cfg = read_run_config(folder, source)
    net = network_for(cfg, folder / "config.yaml")
    weights = folder / "weights.pt"
    try:
        state = torch.load(weights, map_location="cpu", weights_only=True)
    except Exception as err:  # a truncated or foreign file: pickle, zip and torch errors alike
        raise AddresseeError(weights, f"is not a readable PyTorch state dict ({type(err).__name__})") from None
    if isinstance(state, dict) and "head.1.weight" in state:  # saved before the part-built network
        state = {_renamed(key): tensor for key, tensor in state.items()}
    try:
        net.load_state_dict(state)
    except (RuntimeError, TypeError, AttributeError) as err:
        lines = str(err).strip().splitlines()
        detail = lines[1].strip() if len(lines) > 1 else first_line(err)
        raise AddresseeError(weights, f"does not fit the {describe_model(cfg)} of its config.yaml ({detail})") from None
    net.run = TrainedRun(str(source), folder, cfg)
    return net.eval()


def _renamed(key: str) -> str:
    for old, new in LEGACY_KEYS:
        if key.startswith(old):
            return new + key[len(old) :]
    return key


def untrained_run(
    folder: str | Path,
    fusion: str = "intermediate",
    head: str = "three_class",
    image_size: int = 160,
    seed: int = 0,
    model: str | None = None,
) -> Path:
    """A run folder as `train.py` leaves one (`config.yaml` + `weights.pt`) with seeded random weights:
    what latency benchmarks and tests need, where the cost, not the answer, matters. `model`: a model
    preset (conf/model, e.g. "xae") instead of the 2023 model with `fusion` and `image_size`."""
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
