"""Training cost per fusion on this machine: one step (10 sequences) and one epoch.

    python benchmarks/bench_train.py [--epoch] [Hydra overrides]      (make bench)

Each fusion is built exactly as `python train.py` builds it (`addressee.training.build`: datamodule,
LightningModule with its input transform, optimisers and scheduler from conf/optim, the configured
fusion parameters) and trained by a real Lightning `Trainer`: a step is the module's own
`training_step`, timed by a callback as the median of 5 steps after 1 warm-up, data loading included.
The epoch time is measured by running a full training epoch when `--epoch` is given (minutes per face
model on a CPU), otherwise estimated as steps-per-epoch × step time, and printed as such.
"""

from __future__ import annotations

import statistics
import sys
import time

import lightning as L
import torch

from addressee.config import compose
from addressee.models import FUSIONS
from addressee.training.build import build_datamodule, build_module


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
    """Train `fusion` for `steps` optimisation steps (None: one whole epoch) with the run's own pieces."""
    fused = compose([*overrides, f"fusion={fusion}"])
    L.seed_everything(fused.seed, verbose=False)
    dm, module = build_datamodule(fused, quiet=True), build_module(fused)
    timer = StepTimer()
    trainer = L.Trainer(
        accelerator="cpu",
        max_epochs=1,
        limit_train_batches=steps,
        limit_val_batches=0,
        num_sanity_val_steps=0,
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        callbacks=[timer],
    )
    trainer.fit(module, datamodule=dm)
    return timer


def main(argv: list[str]) -> None:
    full_epoch = "--epoch" in argv
    overrides = [a for a in argv if a != "--epoch"]
    cfg = compose(overrides)
    dm = build_datamodule(cfg, quiet=True)
    dm.setup("fit")
    steps_per_epoch = len(dm.train_dataloader())
    print(f"{torch.get_num_threads()} CPU threads, {steps_per_epoch} steps per epoch (fold {dm.fold})")
    for fusion in FUSIONS:
        times = run_steps(overrides, fusion, 6).times[1:]  # the first step warms up
        step_s = statistics.median(times)
        if full_epoch:
            epoch = f"{sum(run_steps(overrides, fusion, None).times):7.0f} s measured"
        else:
            epoch = f"{step_s * steps_per_epoch:7.0f} s estimated"
        batch = cfg.data.batch_size
        print(f"{fusion:<13} step {step_s:6.2f} s ({batch / step_s:5.1f} sequences/s)   epoch {epoch}")


if __name__ == "__main__":
    main(sys.argv[1:])
