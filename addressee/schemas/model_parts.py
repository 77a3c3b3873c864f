"""The model's part of `python train.py`'s config: the network's five parts and its optimiser groups
(conf/model), the 2023 model's fusion and optimiser settings (conf/fusion, conf/optim) and the input
transforms (conf/input). A part's own arguments are its class's to check, when the network is built
(addressee/models/assembly.py)."""

import importlib
import inspect
from typing import Literal

from pydantic import Field, model_validator

from addressee.paths import group_options
from addressee.schemas.fields import (
    BlocksOf,
    Check,
    Choice,
    Flag,
    ListOf,
    Maybe,
    Number,
    Probability,
    Schema,
    Text,
    Variants,
    Whole,
    is_number,
    refuse,
)

#: The 2023 model's fusions: the options of the `fusion` group, as its files under conf/fusion/ name them.
FUSIONS = group_options("fusion")
#: The network's modules an optimiser group takes or `frozen` leaves out (`AddresseeNet`; a test holds them).
NetworkPart = Literal["face_encoder", "pose_encoder", "fusion", "fusion.merge", "fusion.temporal", "head"]

Target = Text("a class path")
#: `_partial_: true`: the optimisers and scheduler are built later, over the network's parameters.
Partial = Check("true (built later, over the network's parameters)", lambda v: v is True, "yes", False).field()


def by_target(block: dict) -> str | None:
    """A block's variant: its `_target_`; "" for an empty option (none, last); None (unknown) for keys
    without a `_target_`."""
    return block.get("_target_", None if block else "")


class Fusion(Schema):
    """conf/fusion/<name>.yaml: the 2023 model's fusion, by the name of its file (its parts are the model's)."""

    name: Choice(*FUSIONS)


class Optimizer(Schema):
    """A torch.optim class's arguments (`lr`, `weight_decay`, and those SGD and Adam add when set)."""

    target: Target = Field(alias="_target_")
    partial: Partial = Field(alias="_partial_")
    lr: Number("a learning rate > 0", gt=0)
    weight_decay: Number("a weight decay ≥ 0", ge=0)
    momentum: Number("a momentum ≥ 0", ge=0) = None
    dampening: Number("a dampening ≥ 0", ge=0) = None
    nesterov: Flag() = None
    betas: ListOf(Probability(), "a list of two coefficients from 0 to 1", empty=False) = None
    eps: Number("an epsilon > 0", gt=0) = None
    amsgrad: Flag() = None
    maximize: Flag() = None
    fused: Flag() = None  # one fused kernel per step (SGD, Adam, AdamW on the CPU): docs/training.md
    foreach: Flag() = None  # the multi-tensor implementation, for an optimiser without a fused one (RMSprop)

    @model_validator(mode="after")
    def _fused_where_torch_has_it(self):
        if self.fused and self.foreach:
            raise refuse("is true beside foreach: true; torch runs one implementation, so set one of them", "fused")
        if self.fused and not has_argument(self.target, "fused"):
            raise refuse(f"is true but {self.target} has no fused implementation; use foreach: true", "fused")
        return self


def has_argument(target: str, name: str) -> bool:
    """Whether the class at `target` (a torch.optim path) takes the keyword `name`; an unknown path is
    left for instantiation to refuse."""
    module, _, attribute = target.rpartition(".")
    try:
        cls = getattr(importlib.import_module(module), attribute)
    except (ImportError, AttributeError, ValueError):
        return True
    return name in inspect.signature(cls).parameters


class FaceOptimizer(Optimizer):
    momentum: Number("a momentum ≥ 0", ge=0)  # SGD's, in conf/optim/paper.yaml


class StepLR(Schema):
    target: Target = Field(alias="_target_")
    partial: Partial = Field(alias="_partial_")
    step_size: Whole(1, "a number of epochs ≥ 1")
    gamma: Number("a factor > 0", gt=0)


class Optim(Schema):
    """conf/optim/<name>.yaml: the 2023 model's two optimiser groups' settings (conf/model/paper2023.yaml)."""

    face: FaceOptimizer
    other: Optimizer
    scheduler: StepLR | None
    frozen: ListOf(Choice(NetworkPart), "a list of network parts (face_encoder, pose_encoder, fusion, head)")


class Input(Schema):
    """The 2023 model's input transform (conf/input/paper2023.yaml, addressee/models/transform.py, method §5)."""

    target: Target = Field(alias="_target_")
    image_size: Whole(1, "a face size in pixels")
    pose_shift: Flag()
    invert_p: Probability()
    sharpness_p: Probability()
    sharpness_factor: Number("a sharpness factor ≥ 0", ge=0)


class Input50(Schema):
    """The follow-up models' input transform (conf/input/faces50.yaml, addressee/models/transform50.py, method §14)."""

    target: Target = Field(alias="_target_")
    mean: ListOf(Probability(), "a list of three channel means from 0 to 1", empty=False)
    std: ListOf(Number("a standard deviation > 0", gt=0), "a list of three standard deviations > 0", empty=False)
    pose_shift: Flag()
    rotation: Number("an angle in degrees ≥ 0", ge=0)
    brightness: Number("a brightness range ≥ 0", ge=0)
    contrast: Number("a contrast range ≥ 0", ge=0)
    saturation: Number("a saturation range ≥ 0", ge=0)
    hue: Number("a hue range from 0 to 0.5", ge=0, le=0.5)
    blur_kernel: Whole(1, "an odd kernel size ≥ 1 (1: no blur)")
    blur_sigma: ListOf(Number("a sigma > 0", gt=0), "a list of two sigmas > 0 (low, high)", empty=False)


Inputs = Variants("_target_", {"addressee.models.transform.InputTransform": Input,
                               "addressee.models.transform50.FaceTransform50": Input50}, by_target)  # fmt: skip


def is_part(value) -> bool:
    """A part block: a `_target_` class of addressee.models.blocks and its arguments (scalars or lists);
    the arguments themselves are checked by the part's class when the network is built."""
    if not isinstance(value, dict) or not str(value.get("_target_", "")).startswith("addressee.models.blocks."):
        return False
    return all(v is None or isinstance(v, str | bool | list) or is_number(v) for v in value.values())


Part = Check(
    "a part: a _target_ class of addressee.models.blocks and its arguments", is_part, "abc", {"_target_": "os.system"}
).field()


class GroupOptimizer(Optimizer):
    weight_decay: Number("a weight decay ≥ 0", ge=0) = None  # torch's default (0) unless set


class ExponentialLR(Schema):
    target: Target = Field(alias="_target_")
    partial: Partial = Field(alias="_partial_")
    gamma: Number("a factor > 0", gt=0)


Schedulers = Variants("_target_", {"torch.optim.lr_scheduler.StepLR": StepLR,
                                   "torch.optim.lr_scheduler.ExponentialLR": ExponentialLR}, by_target)  # fmt: skip


class OptimizerGroup(Schema):
    """One optimiser over the network modules it names (`parts: null`: every parameter no other group takes)."""

    parts: Maybe(
        ListOf(Choice(NetworkPart), "a list of network parts (face_encoder, …, fusion.merge, head)", empty=False)
    )
    optimizer: GroupOptimizer
    scheduler: Schedulers.field(nullable=True)


class Model(Schema):
    """conf/model/<name>.yaml: the network's five parts (addressee/models/network.py; an encoder may be null,
    for a model that does not use that modality) and its optimiser groups, by name."""

    name: Text("a model name")
    face: Maybe(Part)
    pose: Maybe(Part)
    merge: Part
    temporal: Part
    classifier: Part
    optimizers: BlocksOf(OptimizerGroup)
    frozen: ListOf(Choice(NetworkPart), "a list of network parts (face_encoder, pose_encoder, fusion, head)") = None
