"""Training cost per fusion on this machine: one step (10 sequences) and one epoch, then a per-part
roofline of one model's step.

    python benchmarks/bench_train.py [--epoch] [--roofline FUSION|none] [--no-steps] [Hydra overrides]      (make bench)

Each fusion is built exactly as `python train.py` builds it (`addressee.training.build`: datamodule,
LightningModule with its input transform, optimisers and scheduler from conf/optim, the configured
fusion parameters) and trained by a real Lightning `Trainer`: a step is the module's own
`training_step`, timed by a callback as the median of 5 steps after 3 warm-up ones, data loading
included.
The epoch time is measured by running a full training epoch when `--epoch` is given (minutes per face
model on a CPU), otherwise estimated as steps-per-epoch × step time, and printed as such.

The roofline (`benchmarks/roofline.py`; `--roofline intermediate` by default) takes one real batch of the
fold's training split through the model as `train.py` builds it, under its precision (`trainer=cpu_fast`, bf16
autocast, unless the overrides name a trainer), and prints per part — each face convolution, pooling and activation,
the 18,496 → 4,624 linear, the pose encoder, the LSTM, the heads, the optimisers' step, the input
transform and the data loader — its forward and backward time, FLOPs, bytes moved and the fraction of this
CPU's peak (a bf16 and an fp32 matmul and a copy, measured in the same run) it reaches.
`--no-steps` prints the roofline alone.
"""

from __future__ import annotations

import contextlib
import logging
import statistics
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import lightning as L
import torch
import torch.nn.functional as F
from omegaconf import DictConfig
from roofline import (
    Row,
    capture_inputs,
    measure_peaks,
    median_s,
    optimizer_row,
    part_row,
    print_roofline,
    transform_row,
)
from torch import nn

from addressee.config import compose
from addressee.data.datamodule import AddresseeDataModule
from addressee.models.assembly import FUSIONS
from addressee.models.network import AddresseeNet
from addressee.training.build import build_datamodule, build_module, build_trainer, native_precision
from addressee.training.memory import keep_freed_memory


class StepTimer(L.Callback):
    """Wall time of every training batch, from the end of the previous one (loading included)."""

    def __init__(self) -> None:
        self.times: list[float] = []
        self.last = 0.0

    def on_train_epoch_start(self, trainer, pl_module) -> None:
        self.last = time.perf_counter()

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx) -> None:
        now = time.perf_counter()
        self.times.append(now - self.last)
        self.last = now


def fit_steps(
    overrides: list[str], steps: int | None, callbacks: Callable[[StepTimer], list[L.Callback]] | None = None
) -> tuple[StepTimer, DictConfig, AddresseeDataModule]:
    """Train the model of `overrides` for `steps` optimisation steps (None: one whole epoch) with the run's
    own pieces and its own Trainer settings (conf/trainer), validation and logging left out: the steps'
    timer, the composed config and the datamodule. `callbacks`: more callbacks, made from the timer."""
    limit = f"trainer.limit_train_batches={steps}" if steps else "trainer.limit_train_batches=null"
    run = [*overrides, "trainer.max_epochs=1", limit, "trainer.limit_val_batches=0"]
    cfg = compose([*run, "trainer.enable_progress_bar=false", "logger=none", "callbacks/stopping=none"])
    native_precision(cfg)  # trainer=cpu_fast: fp32 where the CPU has no fast bf16, as train.py does
    L.seed_everything(cfg.seed, verbose=False)
    dm, module, timer = build_datamodule(cfg, quiet=True), build_module(cfg), StepTimer()
    every = [timer, *(callbacks(timer) if callbacks else [])]
    with tempfile.TemporaryDirectory() as out:
        build_trainer(cfg, every, False, Path(out)).fit(module, datamodule=dm)
    return timer, cfg, dm


def run_steps(overrides: list[str], fusion: str, steps: int | None) -> StepTimer:
    """Train `fusion` for `steps` optimisation steps (None: one whole epoch), as `fit_steps` does."""
    return fit_steps([*overrides, f"fusion={fusion}"], steps)[0]


def describe(module: nn.Module) -> str:
    if isinstance(module, nn.Conv2d):
        k = "×".join(map(str, module.kernel_size))
        return f"conv {module.in_channels}→{module.out_channels} {k}"
    if isinstance(module, nn.Linear):
        return f"linear {module.in_features:,}→{module.out_features:,}"
    if isinstance(module, nn.LSTM):
        return f"LSTM {module.input_size:,}→{module.hidden_size}"
    if isinstance(module, nn.MaxPool2d):
        return f"max-pool {module.kernel_size}"
    if isinstance(module, nn.LeakyReLU):
        return "leaky-relu"
    return type(module).__name__


def parts_of(net: nn.Module) -> dict[str, nn.Module]:
    """The roofline's parts: for the 2023 network each layer of the face encoder, the pose encoder whole,
    each LSTM and linear layer of the fusion, the head whole; for a composed network its five parts."""
    if not (isinstance(net, AddresseeNet) and net.name in FUSIONS):  # a 2023 network, by its fusion
        return {name: child for name, child in net.named_children() if name != "transform"}
    parts: dict[str, nn.Module] = {}
    if net.face_encoder is not None:
        layers = [*net.face_encoder.features, *net.face_encoder.project]
        # numbered in network order: the two max-pools (and the activations) would share a description
        parts |= {f"face {i} {describe(m)}": m for i, m in enumerate(layers) if not isinstance(m, nn.Flatten)}
    if net.pose_encoder is not None:
        parts["pose encoder (4 conv, 2 linear)"] = net.pose_encoder
    for name, m in net.fusion.named_modules():
        if isinstance(m, nn.LSTM | nn.Linear):
            parts[f"fusion {name} {describe(m)}"] = m
    parts["head (leaky-relu, linear, log-softmax)"] = net.head
    return parts


def roofline(overrides: list[str], fusion: str, repeats: int = 5) -> None:
    """The per-part roofline of `fusion`'s training step as `train.py` builds it (see the module's doc)."""
    fast = [] if any(o.startswith("trainer=") for o in overrides) else ["trainer=cpu_fast"]
    cfg = compose([*fast, *overrides, f"fusion={fusion}", "logger=none"])
    precision = str(cfg.trainer.precision)
    if precision not in ("bf16-mixed", "32-true", "32"):
        sys.exit(f"the roofline runs the CPU's precisions (bf16-mixed, 32-true), not trainer.precision={precision}")
    autocast = torch.bfloat16 if precision == "bf16-mixed" else None
    L.seed_everything(cfg.seed, verbose=False)
    dm = build_datamodule(cfg, quiet=True)
    dm.setup("fit")
    loader = dm.train_dataloader()
    batches = iter(loader)
    batch = next(batches)
    module = build_module(cfg).train()
    configured = module.configure_optimizers()
    optimizers = list(configured[0] if isinstance(configured, tuple) else configured)
    cast = (lambda: torch.autocast("cpu", dtype=autocast)) if autocast else contextlib.nullcontext
    if cfg.trainer.keep_freed_memory:
        keep_freed_memory()  # as build_trainer does for a run
    net = module.net
    inputs = module._inputs(batch)

    def forward():
        with cast():
            return F.nll_loss(net(*inputs).float(), batch["label"])

    parts = parts_of(net)
    captured = capture_inputs(net, parts, forward)
    rows = [part_row(name, part, captured[name], autocast, repeats) for name, part in parts.items()]
    # the whole step, together: forward, backward, the optimisers (their state exists after the first)
    timings: dict[str, list[float]] = {"forward": [], "backward": [], "optimiser step": []}
    for i in range(repeats + 2):
        for opt in optimizers:
            opt.zero_grad()
        t0 = time.perf_counter()
        loss = forward()
        t1 = time.perf_counter()
        loss.backward()
        t2 = time.perf_counter()
        for opt in optimizers:
            opt.step()
        t3 = time.perf_counter()
        if i >= 2:
            for key, seconds in zip(timings, (t1 - t0, t2 - t1, t3 - t2), strict=True):
                timings[key].append(seconds)
    rows.append(optimizer_row(optimizers, repeats))
    rows.append(transform_row("input transform (augment, resize)", lambda: module._inputs(batch), repeats))
    load = median_s(lambda: next(batches, None) or next(iter(loader)), repeats)
    rows.append(Row(f"data loader ({loader.num_workers} workers)", load, 0.0, 0, 0, torch.float32))
    whole = {key: statistics.median(v) for key, v in timings.items()}
    peaks = measure_peaks()
    names = " + ".join(type(o).__name__ + ("(fused)" if o.defaults.get("fused") else "") for o in optimizers)
    title = (
        f"roofline: {fusion} fusion, trainer.precision={precision}, channels-last {bool(cfg.trainer.channels_last)}, "
        f"freed memory kept {bool(cfg.trainer.keep_freed_memory)}, batch {len(batch['label'])}, optimisers {names}"
    )
    print_roofline(rows, peaks, title, whole)


def main(argv: list[str]) -> None:
    logging.getLogger("lightning.pytorch").setLevel(logging.WARNING)  # one line per fusion, not Lightning's
    warnings.filterwarnings("ignore", module="lightning")
    full_epoch = "--epoch" in argv
    roofline_fusion = "intermediate"
    if "--roofline" in argv:
        at = argv.index("--roofline")
        if at + 1 >= len(argv) or argv[at + 1] not in (*FUSIONS, "none"):
            sys.exit(f"--roofline takes a fusion ({', '.join(FUSIONS)}) or none")
        roofline_fusion = argv[at + 1]
        argv = argv[:at] + argv[at + 2 :]
    steps = "--no-steps" not in argv
    overrides = [a for a in argv if a not in ("--epoch", "--no-steps")]
    cfg = compose(overrides)
    dm = build_datamodule(cfg, quiet=True)
    dm.setup("fit")
    steps_per_epoch = len(dm.train_dataloader())
    print(f"{torch.get_num_threads()} CPU threads, {steps_per_epoch} steps per epoch (fold {dm.fold})")
    for fusion in FUSIONS if steps else ():
        times = run_steps(overrides, fusion, 8).times[3:]  # the first steps warm up (optimiser state)
        step_s = statistics.median(times)
        if full_epoch:
            epoch = f"{sum(run_steps(overrides, fusion, None).times):7.0f} s measured"
        else:
            epoch = f"{step_s * steps_per_epoch:7.0f} s estimated"
        batch = cfg.data.batch_size
        print(f"{fusion:<13} step {step_s:6.2f} s ({batch / step_s:5.1f} sequences/s)   epoch {epoch}")
    if roofline_fusion != "none":
        roofline(overrides, roofline_fusion)


if __name__ == "__main__":
    main(sys.argv[1:])
