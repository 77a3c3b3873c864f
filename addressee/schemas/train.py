"""`python train.py`: conf/config.yaml with its groups, every key of the composed config (the trainer's
Lightning arguments: schemas/trainer.py; the model's: schemas/model_parts.py). Checked by
`training.checks.check_config` before anything is built; what needs the network's code, files or Hydra's
state (a part's arguments, a checkpoint to resume, DDP in a multirun) is checked there, after this."""

from pydantic import Field, model_validator

from addressee.labels import Labeling
from addressee.schemas.fields import (
    Check,
    Choice,
    Flag,
    ListOf,
    MappingOf,
    Maybe,
    Number,
    Schema,
    Text,
    Variants,
    Whole,
    is_number,
    refuse,
)
from addressee.schemas.model_parts import Fusion, Inputs, Model, Optim, Target, by_target
from addressee.schemas.serving import ExplainOptions
from addressee.schemas.trainer import Trainer

Seed = Whole(0, "a whole number ≥ 0")
Slot = Whole(0, "a slot index ≥ 0")
Metric = Text("a logged metric (val/loss)")
Mode = Choice("min", "max")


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


class Head(Schema):
    name: Choice(Labeling)


class Nothing(Schema):
    """An empty group option (callbacks/stopping=none, callbacks/checkpoint=last, logger=none)."""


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
    study: Maybe(Text("an Optuna study name"))
    storage: Maybe(Text("an Optuna storage URL"))
    trial: Maybe(Whole(0, "a trial number ≥ 0"))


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
