"""The follow-up code's checkpoints ↔ our run folders (method §14).

The XAE code saves each sub-network's state dict on its own: `face_net_model.pth`, `pose_net_model.pth`,
`self_attention_net_model.pth` (models with the face-versus-pose attention) and
`post_fusion_net_model.pth`. `import_checkpoints` reads such a folder for a model preset (`xae`, `iae` or an
ablation), renames every tensor to our parts' names and writes a run folder (`config.yaml` + `weights.pt`)
that every command loads; `export_checkpoints` writes our weights back in their layout (for checks that run
their modules on our weights). The renaming is one table per part class, below; a tensor is never changed,
except XAE's scoring vector, which our `ModalityAttention` holds as a 1-row Linear weight.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf
from torch import nn

from addressee.errors import AddresseeError
from addressee.files import atomic_dir
from addressee.models.assembly import build_network
from addressee.paths import group_options

#: Their file per part of ours (the prefix of our state dict's keys).
FILES: dict[str, str] = {
    "face_encoder": "face_net_model.pth",
    "pose_encoder": "pose_net_model.pth",
    "fusion.merge": "self_attention_net_model.pth",
    "post_fusion": "post_fusion_net_model.pth",  # their temporal part and classifier, in one module
}

#: Our part class → {their tensor name → ours} (the ViT is timm's layout already: names kept).
RENAMES: dict[str, dict[str, str]] = {
    "FaceCNN50": {
        "conv_layer1": "features.0", "conv_layer2": "features.2", "conv_layer3": "features.6",
        "conv_layer4": "features.8", "fc1": "project.0", "fc2": "project.2",
    },
    "PoseMLP": {"fc1": "project.0", "fc2": "project.2"},
    "ModalityAttention": {"WK": "key", "W": "inner.weight", "b": "inner.bias", "WD": "score.weight"},
    "GRULast": {"gru": "fusion.temporal.gru", "fc1": "head.hidden", "fc2": "head.out"},
    "RecurrentAttention": {
        "gru": "fusion.temporal.gru", "WQ": "fusion.temporal.query", "WV": "fusion.temporal.value",
        "WK": "fusion.temporal.key", "MLP": "head.out",
    },
}  # fmt: skip
#: Tensors whose shape differs: (their → ours, ours → theirs).
RESHAPES: dict[str, tuple[Callable[[torch.Tensor], torch.Tensor], Callable[[torch.Tensor], torch.Tensor]]] = {
    "fusion.merge.score.weight": (lambda t: t.unsqueeze(0), lambda t: t.squeeze(0))
}


def _rename(name: str, table: dict[str, str]) -> str:
    """`conv_layer1.weight` → `features.0.weight` by the longest matching prefix (whole dotted names)."""
    for theirs in sorted(table, key=len, reverse=True):
        if name == theirs or name.startswith(theirs + "."):
            return table[theirs] + name[len(theirs) :]
    return name


def layout(net: nn.Module) -> dict[str, tuple[str, dict[str, str]]]:
    """Their file → (the prefix our keys get, their-name → our-name table) for the parts `net` has."""
    temporal = type(net.fusion.temporal).__name__  # type: ignore[union-attr]
    out = {
        FILES["face_encoder"]: ("face_encoder.", RENAMES.get(type(net.face_encoder).__name__, {})),
        FILES["pose_encoder"]: ("pose_encoder.", RENAMES.get(type(net.pose_encoder).__name__, {})),
        FILES["post_fusion"]: ("", RENAMES[temporal]),
    }
    merge = type(net.fusion.merge).__name__  # type: ignore[union-attr]
    if merge in RENAMES:  # a merge with weights (the face-versus-pose attention); concatenation has none
        out[FILES["fusion.merge"]] = ("fusion.merge.", RENAMES[merge])
    return out


def _read(path: Path) -> dict[str, torch.Tensor]:
    if not path.is_file():
        raise AddresseeError(path, "is missing: this model's checkpoint folder needs it")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # a truncated or foreign file: pickle, zip and torch errors alike
        raise AddresseeError(path, f"is not a readable PyTorch state dict ({type(err).__name__})") from None
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise AddresseeError(path, "is not a state dict (a mapping of tensor names to tensors)")
    return state


def to_ours(folder: Path, net: nn.Module) -> dict[str, torch.Tensor]:
    """Their checkpoint folder → a state dict for `net`, checked key by key and shape by shape."""
    ours = net.state_dict()
    state: dict[str, torch.Tensor] = {}
    for file, (prefix, table) in layout(net).items():
        for name, tensor in _read(folder / file).items():
            key = prefix + _rename(name, table)
            if key not in ours:
                raise AddresseeError(folder / file, f"holds {name}, which this model has no place for (as {key})")
            if key in RESHAPES:
                tensor = RESHAPES[key][0](tensor)
            if tuple(tensor.shape) != tuple(ours[key].shape):
                shape, want = tuple(tensor.shape), tuple(ours[key].shape)
                raise AddresseeError(folder / file, f"{name} has shape {shape}; this model's {key} needs {want}")
            state[key] = tensor
    missing = [k for k in ours if k not in state]
    if missing:
        raise AddresseeError(folder, f"lacks {len(missing)} of this model's tensors (first: {missing[0]})")
    return state


def to_theirs(net: nn.Module) -> dict[str, dict[str, torch.Tensor]]:
    """`net`'s weights as their files hold them: file name → state dict."""
    ours = net.state_dict()
    out: dict[str, dict[str, torch.Tensor]] = {}
    for file, (prefix, table) in layout(net).items():
        inverse = {v: k for k, v in table.items()}
        part: dict[str, torch.Tensor] = {}
        for key, tensor in ours.items():
            if not key.startswith(prefix):
                continue
            if file == FILES["post_fusion"] and key.startswith(("face_encoder.", "pose_encoder.", "fusion.merge.")):
                continue
            if key in RESHAPES:
                tensor = RESHAPES[key][1](tensor)
            part[_rename(key[len(prefix) :], inverse)] = tensor.clone()
        out[file] = part
    return out


def model_config(variant: str, overrides: list[str] = ()) -> DictConfig:  # type: ignore[assignment]
    """The run config of model preset `variant` (conf/model/<variant>.yaml) with `overrides`."""
    from addressee.config import compose

    presets = [name for name in group_options("model") if name != "paper2023"]
    if variant == "paper2023":
        raise AddresseeError("variant=paper2023", "is the 2023 model, which the XAE code does not save")
    if variant not in presets:
        raise AddresseeError(f"variant={variant}", f"is not a model preset; expected one of {', '.join(presets)}")
    return compose([f"model={variant}", *overrides])  # a bad override: compose's one-line error


def is_checkpoint_folder(folder: Path) -> bool:
    """Whether `folder` holds the XAE code's saved sub-networks (its post-fusion file) rather than a run."""
    return (folder / FILES["post_fusion"]).is_file() and not (folder / "config.yaml").is_file()


def read_state(folder: Path, cfg: DictConfig, net: nn.Module, fresh_merge: bool = False) -> dict[str, torch.Tensor]:
    """Their checkpoint folder → the state dict of `net` (built from `cfg`). `fresh_merge`: the modality
    attention as freshly initialised (seed 0) instead of `self_attention_net_model.pth` — how the XAE code's
    statistics script scored XAE, which never loads that file (docs/models.md). The file must still be
    there and fit."""
    if not folder.is_dir():
        raise AddresseeError(folder, "is not a folder of the XAE code's saved state dicts")
    state = to_ours(folder, net)
    if fresh_merge:
        torch.manual_seed(0)
        fresh = build_network(cfg).state_dict()
        state.update({k: v for k, v in fresh.items() if k.startswith("fusion.merge.")})
    return state


def import_checkpoints(
    folder: str | Path,
    out: str | Path,
    variant: str = "xae",
    overrides: list[str] = (),  # type: ignore[assignment]
    fresh_merge: bool = False,
) -> Path:
    """Their checkpoint folder → our run folder `out` (config.yaml + weights.pt), written whole or not at all."""
    folder, out = Path(folder), Path(out)
    cfg = model_config(variant, list(overrides))
    net = build_network(cfg)
    net.load_state_dict(read_state(folder, cfg, net, fresh_merge))
    with atomic_dir(out) as tmp:
        OmegaConf.save(cfg, tmp / "config.yaml", resolve=True)
        torch.save(net.state_dict(), tmp / "weights.pt")
    return out


def export_checkpoints(net: nn.Module, folder: str | Path) -> list[Path]:
    """`net`'s weights written as their files, into `folder` (made if needed)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for file, state in to_theirs(net).items():
        torch.save(state, folder / file)
        written.append(folder / file)
    return written
