"""conf/trainer: Lightning Trainer arguments. The keys our YAML sets are required; every other Trainer
argument may be added (`+trainer.gradient_clip_val=1.0`) and is checked too — its default is Lightning's,
which is why those fields, alone in the schemas, are not required. A key that is no Trainer argument is
refused with the nearest one. `callbacks`, `logger`, `default_root_dir` and `enable_checkpointing` are
not here: the run sets them (training/build.py). A test holds the list to Lightning's signature."""

from typing import Any, Literal

from addressee.schemas.fields import (
    Check,
    Choice,
    Flag,
    Maybe,
    Number,
    Schema,
    Text,
    Whole,
    is_int,
)

#: Lightning's accepted precisions (lightning.fabric.connector._PRECISION_INPUT; a test holds them equal).
Precision = Literal[
    "32-true", "bf16-mixed", "16-mixed", "bf16-true", "16-true", "64-true", "transformer-engine",
    "transformer-engine-float16", 64, 32, 16, "64", "32", "16", "bf16",
]  # fmt: skip
#: Lightning's accelerator names: its registry's, plus "gpu" and "auto" (a test holds them equal).
Accelerator = Literal["auto", "cpu", "cuda", "gpu", "mps", "tpu"]


def _epochs_special(value: Any) -> str | None:
    if is_int(value) and value == 0:
        return "is 0: the run would test an untrained network; use 1 or more epochs"
    return None


#: method §7 trains at most 50 epochs; 0 would test untrained weights, -1 is Lightning's "no limit".
Epochs = Check(
    "a number of epochs (≥ 1, or -1 for no limit)",
    lambda v: is_int(v) and (v >= 1 or v == -1),
    "abc",
    -2,
    special=_epochs_special,
).field()


def _is_batches(value: Any) -> bool:
    return (is_int(value) and value >= 0) or (isinstance(value, float) and 0.0 <= value <= 1.0)


def _is_fast_dev_run(value: Any) -> bool:
    return isinstance(value, bool) or (is_int(value) and value >= 0)


BATCHES = "a number of batches ≥ 0 or a fraction from 0.0 to 1.0"
#: `limit_*_batches`: a number of batches, or a fraction of them; null = all.
Batches = Maybe(Check(BATCHES, _is_batches, "abc", 1.5).field())


def _is_devices(value: Any) -> bool:
    if is_int(value):
        return value >= 1 or value == -1
    if isinstance(value, list):
        return len(value) > 0 and all(is_int(d) and d >= 0 for d in value)
    if not isinstance(value, str):
        return False
    return value == "auto" or all(p.strip().lstrip("-").isdigit() for p in value.split(","))  # "2", "-1", "0,1"


Devices = Check("a number of devices (-1 = all), a list of device indices or auto", _is_devices, [], 0).field()
WholeSteps = Maybe(Whole(-1, "a whole number of steps ≥ 0, or -1"))


class Trainer(Schema):
    # the keys of conf/trainer/cpu.yaml, which every trainer preset extends
    accelerator: Choice(Accelerator)
    devices: Devices
    precision: Choice(Precision)
    max_epochs: Maybe(Epochs)
    deterministic: Choice(True, False, "warn")
    num_sanity_val_steps: Whole(-1, "a number of batches ≥ 0 (-1 = all)")
    log_every_n_steps: Whole(1, "a number of steps ≥ 1")
    enable_progress_bar: Flag()
    enable_model_summary: Flag()
    limit_train_batches: Batches
    limit_val_batches: Batches
    limit_test_batches: Batches
    channels_last: Flag()  # not a Trainer argument: the face CNN's memory format (training/build.py)
    bf16_where_native: Flag()  # not a Trainer argument: bf16 only on a CPU with fast bf16 (training/build.py)
    keep_freed_memory: Flag()  # not a Trainer argument: large blocks kept for the next step (training/memory.py)
    fill_uninitialized_memory: Flag()  # not a Trainer argument: torch's NaN fill of new tensors (training/build.py)
    # every other Trainer argument: Lightning's default when absent
    strategy: Text("a strategy name (auto, ddp, ddp_spawn, fsdp, …)") = None
    num_nodes: Whole(1, "a number of machines ≥ 1") = None
    fast_dev_run: Check("true, false or a number of batches ≥ 0", _is_fast_dev_run, "abc", -1).field() = None
    min_epochs: Maybe(Whole(0, "a number of epochs ≥ 0")) = None
    max_steps: Whole(-1, "a number of steps ≥ 1, or -1 for no limit") = None
    min_steps: WholeSteps = None
    max_time: Maybe(Text("a duration DD:HH:MM:SS")) = None
    limit_predict_batches: Batches = None
    overfit_batches: Check(BATCHES, _is_batches, "abc", -1).field() = None
    val_check_interval: Maybe(Number("a number of batches or a fraction of an epoch, > 0", gt=0)) = None
    check_val_every_n_epoch: Maybe(Whole(1, "a number of epochs ≥ 1")) = None
    accumulate_grad_batches: Whole(1, "a number of batches ≥ 1") = None
    gradient_clip_val: Maybe(Number("a gradient norm or value ≥ 0", ge=0)) = None
    gradient_clip_algorithm: Maybe(Choice("norm", "value")) = None
    benchmark: Maybe(Flag()) = None
    inference_mode: Flag() = None
    use_distributed_sampler: Flag() = None
    profiler: Maybe(Choice("simple", "advanced", "pytorch", "xla")) = None
    detect_anomaly: Flag() = None
    barebones: Flag() = None
    plugins: Maybe(Text("a plugin name")) = None
    sync_batchnorm: Flag() = None
    reload_dataloaders_every_n_epochs: Whole(0, "a number of epochs ≥ 0") = None
    enable_autolog_hparams: Flag() = None
    model_registry: Maybe(Text("a model name")) = None
