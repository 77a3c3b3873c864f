"""`python train.py`: conf/config.yaml with its groups, every key of the composed config (the trainer's
Lightning arguments: schemas/trainer.py). Checked by `training.checks.check_config` before anything is
built; what needs files or Hydra's state (a checkpoint to resume, DDP in a multirun, the face CNN's
minimum size) is checked there, after this."""

import importlib
import inspect
from typing import Literal

from pydantic import Field, model_validator

from addressee.labels import Labeling
from addressee.paths import CONF_DIR
from addressee.schemas.fields import (
    BlocksOf,
    Check,
    Choice,
    Flag,
    ListOf,
    MappingOf,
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
from addressee.schemas.serving import ExplainOptions
from addressee.schemas.trainer import Trainer

#: The 2023 model's fusions: the options of the `fusion` group, as its files under conf/fusion/ name them.
FUSIONS = tuple(sorted(path.stem for path in (CONF_DIR / "fusion").glob("*.yaml")))
#: The network's modules an optimiser group takes or `frozen` leaves out (`AddresseeNet`; a test holds them).
NetworkPart = Literal["face_encoder", "pose_encoder", "fusion", "fusion.merge", "fusion.temporal", "head"]

Target = Text("a class path")
Seed = Whole(0, "a whole number ≥ 0")
Slot = Whole(0, "a slot index ≥ 0")
Units = Whole(1, "a number of units ≥ 1")
Metric = Text("a logged metric (val/loss)")
Mode = Choice("min", "max")
#: `_partial_: true`: the optimisers and scheduler are built later, over the network's parameters.
Partial = Check("true (built later, over the network's parameters)", lambda v: v is True, "yes", False).field()


class Synthetic(Schema):
    seed: Seed
    scale: Number("a corpus scale > 0", gt=0)
    n_slots: Whole(1, "a number of slots ≥ 1")


class Flip(Schema):
    swap_keypoints: Flag()


class Data(Schema):
    """conf/data/synthetic.yaml and conf/data/store.yaml."""

    target: Target = Field(alias="_target_")
    name: Text("a corpus name")
    source: Choice("synthetic", "store")
    path: Maybe(Text("a folder"))
    synthetic: Synthetic
    flip: Flip
    labeling: Choice(Labeling)
    fold: Slot
    seed: Seed
    val_per_class: Whole(0, "a number of sequences ≥ 0")
    batch_size: Whole(1, "a number of sequences ≥ 1")
    num_workers: Whole(0, "a number of processes ≥ 0")

    @model_validator(mode="after")
    def _store_has_a_path(self):
        if self.source == "store" and self.path is None:
            raise refuse("is required with data=store (data.path=DIR)", "path")
        return self


class Fusion(Schema):
    """conf/fusion/<name>.yaml: the 2023 model's fusion, by the name of its file (its parts are the model's)."""

    name: Choice(*FUSIONS)


class Head(Schema):
    name: Choice(Labeling)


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


class Nothing(Schema):
    """An empty group option (callbacks/stopping=none, callbacks/checkpoint=last, logger=none)."""


def by_target(block: dict) -> str | None:
    """A callback's variant: its `_target_`; "" for an empty option (none, last); None (unknown) for keys
    without a `_target_`."""
    return block.get("_target_", None if block else "")


class PaperStopping(Schema):
    target: Target = Field(alias="_target_")
    monitor: Metric
    patience: Whole(1, "a number of epochs ≥ 1")


class LightningStopping(PaperStopping):
    mode: Mode
    min_delta: Number("a change ≥ 0", ge=0) = None
    verbose: Flag() = None
    strict: Flag() = None
    check_finite: Flag() = None
    stopping_threshold: Maybe(Number("a threshold")) = None
    divergence_threshold: Maybe(Number("a threshold")) = None
    check_on_train_epoch_end: Maybe(Flag()) = None
    log_rank_zero_only: Flag() = None


Stopping = Variants("_target_", {"addressee.training.callbacks.PaperEarlyStopping": PaperStopping,
                                 "lightning.pytorch.callbacks.EarlyStopping": LightningStopping, "": Nothing},
                    by_target)  # fmt: skip


class BestCheckpoint(Schema):
    target: Target = Field(alias="_target_")
    filename: Text("a file name")
    monitor: Metric
    mode: Mode
    save_weights_only: Flag()
    save_last: Maybe(Choice(True, False, "link")) = None
    save_top_k: Whole(-1, "a number of checkpoints ≥ 0, or -1 for all") = None
    every_n_epochs: Maybe(Whole(0, "a number of epochs ≥ 0")) = None
    every_n_train_steps: Maybe(Whole(0, "a number of steps ≥ 0")) = None
    verbose: Flag() = None
    auto_insert_metric_name: Flag() = None
    save_on_train_epoch_end: Maybe(Flag()) = None
    save_on_exception: Flag() = None
    enable_version_counter: Flag() = None


Checkpoints = Variants("_target_", {"lightning.pytorch.callbacks.ModelCheckpoint": BestCheckpoint, "": Nothing},
                       by_target)  # fmt: skip


class Callbacks(Schema):
    stopping: Stopping.field(nullable=True)
    checkpoint: Checkpoints.field(nullable=True)


Scalar = Check("a string, number or true/false", lambda v: isinstance(v, str | bool) or is_number(v), [1], {"a": 1})


class MLflowLogger(Schema):
    """Lightning's MLFlowLogger arguments (conf/logger/mlflow.yaml), and those it takes when set."""

    target: Target = Field(alias="_target_")
    experiment_name: Text("an experiment name")
    tracking_uri: Maybe(Text("a tracking URI"))
    artifact_location: Maybe(Text("an artifact URI or folder"))
    run_name: Text("a run name")
    tags: MappingOf(Scalar.field(), "a mapping of tag names to values")
    save_dir: Maybe(Text("a folder")) = None
    prefix: Text("a metric prefix") = None
    run_id: Maybe(Text("a run id")) = None
    synchronous: Maybe(Flag()) = None


Logger = Variants(
    "_target_", {"mlflow": MLflowLogger, "": Nothing}, lambda b: "mlflow" if "_target_" in b else by_target(b)
)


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


class Checkpoint(Schema):
    save: Flag()
    full_state: Flag()
    resume_from: Maybe(Text("a checkpoint file"))
    log_model: Choice("auto", True, False)


class Evaluation(Schema):
    explain: Flag()
    explain_args: ExplainOptions


class Sweep(Schema):
    name: Maybe(Text("a sweep name"))
    skip_finished: Flag()
    folds: Maybe(ListOf(Slot, "a list of slot indices ≥ 0", empty=False))


class Train(Schema):
    # the run's own keys first: a bad `seed` is named as `seed`, not as the `data.seed` that follows it
    fold: Slot
    seed: Seed
    # the 2023 model's groups (conf/model/paper2023.yaml includes them) before the model, whose optimiser
    # groups take their settings from `optim`: a bad `optim.face.lr` is named as such
    fusion: Fusion | None = None
    optim: Optim | None = None
    model: Model
    input: Inputs.field()
    checkpoint: Checkpoint
    output_dir: Maybe(Text("a folder"))
    evaluation: Evaluation
    sweep: Sweep
    data: Data
    head: Head
    callbacks: Callbacks
    trainer: Trainer
    logger: Logger.field(nullable=True)

    @model_validator(mode="after")
    def _data_follows_the_run(self):
        if self.data.labeling != self.head.name:  # conf/data: labeling: ${head.name}
            problem = f"is {self.data.labeling!r} but the head is {self.head.name!r}; leave it to head="
            raise refuse(problem, "data.labeling")
        if self.data.fold != self.fold:  # conf/data: fold: ${fold}
            raise refuse(f"is {self.data.fold} but the run's fold is {self.fold}; set fold= instead", "data.fold")
        return self
