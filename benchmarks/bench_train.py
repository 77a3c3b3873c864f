"""Training cost per fusion on this machine: one step (10 sequences) and one epoch.

    python benchmarks/bench_train.py [--epoch] [Hydra overrides]      (make bench)

Each fusion is built exactly as `python train.py` builds it (`addressee.training.build`: datamodule,
LightningModule with its input transform, optimisers and scheduler from conf/optim, the configured
fusion parameters) and trained by a real Lightning `Trainer`: a step is the module's own
`training_step`, timed by a callback as the median of 5 steps after 3 warm-up ones, data loading
included.
The epoch time is measured by running a full training epoch when `--epoch` is given (minutes per face
model on a CPU), otherwise estimated as steps-per-epoch × step time, and printed as such.
"""

from __future__ import annotations

import logging
import statistics
import sys
import tempfile
import time
import warnings
from pathlib import Path

import lightning as L
import torch

from addressee.config import compose
from addressee.models import FUSIONS
from addressee.training.build import build_datamodule, build_module, build_trainer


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


def run_steps(overrides: list[str], fusion: str, steps: int | None) -> StepTimer:
    """Train `fusion` for `steps` optimisation steps (None: one whole epoch) with the run's own pieces and
    its own Trainer settings (conf/trainer), validation and logging left out."""
    limit = f"trainer.limit_train_batches={steps}" if steps else "trainer.limit_train_batches=null"
    run = [*overrides, f"fusion={fusion}", "trainer.max_epochs=1", limit, "trainer.limit_val_batches=0"]
    cfg = compose([*run, "trainer.enable_progress_bar=false", "logger=none", "callbacks/stopping=none"])
    L.seed_everything(cfg.seed, verbose=False)
    dm, module, timer = build_datamodule(cfg, quiet=True), build_module(cfg), StepTimer()
    with tempfile.TemporaryDirectory() as out:
        build_trainer(cfg, [timer], False, Path(out)).fit(module, datamodule=dm)
    return timer


def main(argv: list[str]) -> None:
    logging.getLogger("lightning.pytorch").setLevel(logging.WARNING)  # one line per fusion, not Lightning's
    warnings.filterwarnings("ignore", module="lightning")
    full_epoch = "--epoch" in argv
    overrides = [a for a in argv if a != "--epoch"]
    cfg = compose(overrides)
    dm = build_datamodule(cfg, quiet=True)
    dm.setup("fit")
    steps_per_epoch = len(dm.train_dataloader())
    print(f"{torch.get_num_threads()} CPU threads, {steps_per_epoch} steps per epoch (fold {dm.fold})")
    for fusion in FUSIONS:
        times = run_steps(overrides, fusion, 8).times[3:]  # the first steps warm up (optimiser state)
        step_s = statistics.median(times)
        if full_epoch:
            epoch = f"{sum(run_steps(overrides, fusion, None).times):7.0f} s measured"
        else:
            epoch = f"{step_s * steps_per_epoch:7.0f} s estimated"
        batch = cfg.data.batch_size
        print(f"{fusion:<13} step {step_s:6.2f} s ({batch / step_s:5.1f} sequences/s)   epoch {epoch}")


if __name__ == "__main__":
    main(sys.argv[1:])
