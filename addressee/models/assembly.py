"""A run config → its untrained network, by one path for every model: each of the five parts of
`cfg.model` (conf/model/<part>/) instantiated from its `_target_` — the encoders whole, the merge,
temporal part and classifier as partials that `AddresseeNet` calls with the sizes of the part before —
and the input transform from `cfg.input`.

`build_model(fusion, head)` is the Python shortcut to the 2023 networks: it composes the same config
`python train.py fusion=… head=…` runs with, and builds from it.
"""

from __future__ import annotations

import functools
import inspect
from contextlib import nullcontext
from typing import Any, cast

import torch
from omegaconf import DictConfig, OmegaConf

from addressee.errors import AddresseeError, first_line
from addressee.labels import Labeling, class_names
from addressee.models.network import AddresseeNet
from addressee.paths import group_options

#: The parts of a model, in the order data flows through them (conf/model/<part>/).
PARTS = ("face", "pose", "merge", "temporal", "classifier")
#: The arguments a part's class is given by `AddresseeNet`, not by its YAML.
WIRED = {"face_features", "pose_features", "in_features", "n_classes"}
#: The encoder parts, each named after the modality it reads.
ENCODERS = ("face", "pose")


#: The 2023 model's fusions (conf/fusion/), the options of `fusion=`.
FUSIONS: tuple[str, ...] = group_options("fusion")


def model_name(cfg: DictConfig) -> str:
    """What a run config trains, in a word: the 2023 model's fusion, or the model's name."""
    return str(OmegaConf.select(cfg, "fusion.name", default=None) or cfg.model.name)


def describe_model(cfg: DictConfig) -> str:
    """e.g. "intermediate fusion, three_class head" or "xae model, three_class head"."""
    kind = "fusion" if OmegaConf.select(cfg, "fusion.name", default=None) else "model"
    return f"{model_name(cfg)} {kind}, {cfg.head.name} head"


def build_network(cfg: DictConfig, check_only: bool = False) -> AddresseeNet:
    """The untrained network of a run config (`model`, `head`, `input`). A part that does not fit is refused
    in one line naming its key (`model.face.embed_dim: …`). `check_only`: built on PyTorch's meta device,
    which allocates and draws nothing — the check a run makes before anything else."""
    from hydra.utils import instantiate

    model = cfg.model
    missing = [part for part in PARTS if part not in model]
    if missing:
        raise AddresseeError("model", f"{model.get('name')!r} lacks its {', '.join(missing)} part(s)")
    built: dict[str, Any] = {}
    with torch.device("meta") if check_only else nullcontext():
        for part in PARTS:  # each part's own error, named by its key: "model.face.embed_dim: must be …"
            if model[part] is None:
                if part not in ENCODERS:
                    raise AddresseeError(f"model.{part}", "is required: every model has one")
                built[part] = None
                continue
            check_arguments(part, model[part])
            try:
                built[part] = instantiate(model[part], _partial_=part not in ENCODERS)
            except Exception as err:  # Hydra wraps the class's own TypeError / ValueError
                raise AddresseeError(f"model.{part}", _cause(err)) from None
        _check_modalities(model, built)
        head = str(cfg.head.name)
        try:
            return AddresseeNet(
                model_name(cfg),
                describe_model(cfg),
                class_names(cast(Labeling, head)),  # a Labeling: the schema checked head.name
                head,
                built["face"],
                built["pose"],
                built["merge"],
                built["temporal"],
                built["classifier"],
                instantiate(cfg.input, _partial_=True),
            )
        except (ValueError, TypeError) as err:  # sizes that do not fit together (merge of unequal embeddings)
            raise AddresseeError("model", first_line(err)) from None


def _check_modalities(model: DictConfig, built: dict[str, Any]) -> None:
    """An encoder for each modality the merge uses, and none for one it does not."""
    uses = getattr(built["merge"].func, "uses", ENCODERS)
    name = built["merge"].func.__name__
    for modality in ENCODERS:
        if modality in uses and built[modality] is None:
            raise AddresseeError(f"model.{modality}", f"is null, but the merge {name} uses the {modality}")
        if modality not in uses and built[modality] is not None:
            raise AddresseeError(f"model.{modality}", f"is set, but the merge {name} does not use the {modality}: null")


def check_arguments(part: str, block: DictConfig) -> None:
    """A part's YAML against its class's constructor: every key one of its arguments, every whole-number
    argument (sizes, depths, heads) a whole number ≥ 1 — refused in one line naming `model.<part>.<key>`."""
    from hydra.utils import get_class

    try:
        cls = get_class(str(block._target_))
    except Exception:  # Hydra's own error for a class path that does not import
        raise AddresseeError(f"model.{part}._target_", f"{block._target_!r} is not an importable class") from None
    parameters = inspect.signature(cls).parameters  # the constructor's, without self
    known = [name for name in parameters if name not in WIRED]
    for item, value in block.items():
        key = str(item)
        if key == "_target_":
            continue
        if key not in parameters or key in WIRED:
            raise AddresseeError(
                f"model.{part}.{key}", f"is not an argument of {cls.__name__}; expected one of {', '.join(known)}"
            )
        annotation = str(parameters[key].annotation)
        whole = annotation.startswith("int") and value is not None
        if whole and (isinstance(value, bool) or not isinstance(value, int) or value < 1):
            raise AddresseeError(f"model.{part}.{key}", f"must be a whole number ≥ 1, not {value!r}")


def _cause(err: BaseException) -> str:
    """The innermost message of a Hydra instantiation error, on one line."""
    while err.__cause__ is not None:
        err = err.__cause__
    return first_line(err)


def build_model(fusion: str, head: str, **overrides: Any) -> AddresseeNet:
    """method §10: the plain 2023 network of `fusion` and `head`, as `python train.py fusion=… head=…`
    builds it. `overrides` set its parts: `pose_repeat` the merge's, `image_size` the input's (and so the
    face encoder's), any other the temporal part's (e.g. `hidden=256`)."""

    if fusion not in FUSIONS:
        raise ValueError(f"unknown fusion {fusion!r}; expected one of {list(FUSIONS)}")
    settings = tuple(paper_setting(name, value) for name, value in overrides.items())
    return build_network(_paper_config(fusion, head, settings))


def paper_setting(name: str, value: Any) -> str:
    """A 2023 fusion setting as the override that sets it: the repetition is the merge's, the face size
    the input's, any other the temporal part's (`hidden=256` → `model.temporal.hidden=256`)."""
    where = {"pose_repeat": "model.merge", "image_size": "input"}.get(name, "model.temporal")
    return f"{where}.{name}={value}"


@functools.lru_cache(maxsize=64)
def _paper_config(fusion: str, head: str, settings: tuple[str, ...]) -> DictConfig:
    """The composed config of a 2023 network, once per choice (building reads it, never changes it)."""
    from addressee.config import compose

    return compose([f"fusion={fusion}", f"head={head}", *settings])
