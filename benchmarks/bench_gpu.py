"""How long the protocols take on a GPU: time per step and per epoch, sequences/s, peak memory, at paper scale.

    python benchmarks/bench_gpu.py [--epochs 1] [--concurrent 1] [--no-compile] [Hydra overrides]

For each fusion of the 2023 model, and for IAE and XAE, one run exactly as `python train.py trainer=gpu`
builds it (bf16 mixed precision, channels-last, each model's own batch, the synthetic corpus at its
paper-like scale), for `--epochs` training epochs with validation: the median step time, sequences/s, the
epoch time and the peak GPU memory (`torch.cuda.max_memory_allocated`); then the same with the network
compiled (`torch.compile`, its warm-up left out of the median step) unless `--no-compile`, so that the
first run on a new device says whether compiling pays there. From them: the 2023 protocol (Exp. 1: 4
fusions × 10 folds; Exp. 2: 2 heads × 5) at up to 50 epochs a run, the follow-up's (10 folds × 5 seeds
of XAE, 8 epochs), and how many runs fit on the device at once by memory.
`--concurrent k` then trains k intermediate-fusion runs at once in k processes on the one device and
prints the throughput gained, which is what a sweep with `hydra/launcher=joblib hydra.launcher.n_jobs=k`
would see. Without a CUDA device it says so and exits 0.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import statistics
import sys
import tempfile
import time
import warnings
from pathlib import Path

import lightning as L
import torch

from addressee.config import compose
from addressee.models.assembly import FUSIONS
from addressee.training.build import build_datamodule, build_module, build_trainer

PAPER_EPOCHS = 50  # method §7: up to 50 epochs a run (early stopping may end sooner)
PROTOCOL_RUNS = {"intermediate": 10, "late": 10, "face": 10, "pose": 10, "binary (intermediate)": 10}
#: The rows: label → train.py overrides (the 2023 model's four fusions, then the follow-up's two models).
MODELS = {**{fusion: [f"fusion={fusion}"] for fusion in FUSIONS}, "IAE": ["model=iae"], "XAE": ["model=xae"]}


class Timer(L.Callback):
    def __init__(self) -> None:
        self.steps: list[float] = []
        self.epochs: list[float] = []

    def on_train_epoch_start(self, trainer, pl_module) -> None:
        torch.cuda.synchronize()
        self.epoch_start = self.last = time.perf_counter()

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx) -> None:
        torch.cuda.synchronize()
        now = time.perf_counter()
        self.steps.append(now - self.last)
        self.last = now

    def on_validation_epoch_end(self, trainer, pl_module) -> None:
        torch.cuda.synchronize()
        self.epochs.append(time.perf_counter() - self.epoch_start)


def train(overrides: list[str], model: list[str], epochs: int, compiled: bool = False) -> dict[str, float]:
    cfg = compose(
        ["trainer=gpu", *model, f"trainer.max_epochs={epochs}", "logger=none", "callbacks/stopping=none",
         "checkpoint.save=false", "trainer.enable_progress_bar=false", *overrides]
    )  # fmt: skip
    L.seed_everything(cfg.seed, verbose=False)
    torch.cuda.reset_peak_memory_stats()
    dm, module, timer = build_datamodule(cfg, quiet=True), build_module(cfg), Timer()
    if compiled:
        module.net.compile()  # in place: the same module, its forward compiled on first use
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        build_trainer(cfg, [timer], False, Path(out)).fit(module, datamodule=dm)
        wall = time.perf_counter() - start
    return {
        "batch": int(cfg.data.batch_size),
        "step_s": statistics.median(timer.steps[5:] or timer.steps),
        "epoch_s": statistics.median(timer.epochs),
        "wall_s": wall,
        "peak_gb": torch.cuda.max_memory_allocated() / 2**30,
    }


def _worker(overrides, epochs, queue) -> None:
    logging.getLogger("lightning.pytorch").setLevel(logging.ERROR)
    warnings.filterwarnings("ignore")
    queue.put(train(overrides, MODELS["intermediate"], epochs)["wall_s"])


def concurrent(overrides: list[str], epochs: int, k: int) -> None:
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    start = time.perf_counter()
    workers = [ctx.Process(target=_worker, args=(overrides, epochs, queue)) for _ in range(k)]
    for w in workers:
        w.start()
    walls = [queue.get() for _ in workers]
    for w in workers:
        w.join()
    total = time.perf_counter() - start
    print(f"{k} concurrent intermediate runs of {epochs} epoch(s): {total:.0f} s in all (each {max(walls):.0f} s)")
    return total


def main(argv: list[str]) -> None:
    logging.getLogger("lightning.pytorch").setLevel(logging.WARNING)
    warnings.filterwarnings("ignore", module="lightning")
    epochs, k, compiled, overrides = 1, 1, True, []
    args = iter(argv)
    for a in args:
        if a == "--epochs":
            epochs = int(next(args))
        elif a == "--concurrent":
            k = int(next(args))
        elif a == "--no-compile":
            compiled = False
        else:
            overrides.append(a)
    if not torch.cuda.is_available():
        print("bench_gpu.py: no CUDA device here; run it on a GPU machine (it measures nothing on a CPU)")
        return
    props = torch.cuda.get_device_properties(0)
    total_gb = props.total_memory / 2**30
    print(f"{props.name}, {total_gb:.0f} GiB, torch {torch.__version__}, bf16 mixed precision, {epochs} epoch(s)")
    results = {}
    for label, model in MODELS.items():
        for compile_it in (False, True) if compiled else (False,):
            r = train(overrides, model, epochs, compile_it)
            if not compile_it:
                results[label] = r
            print(
                f"{label + (' compiled' if compile_it else ''):<22} step {1000 * r['step_s']:7.1f} ms  "
                f"{r['batch'] / r['step_s']:7.1f} sequences/s  epoch {r['epoch_s']:6.1f} s (train + val)  "
                f"peak {r['peak_gb']:5.2f} GiB → {int(total_gb // max(r['peak_gb'], 1e-3))} such runs fit by memory"
            )
    epoch_s = {
        **{f: results[f]["epoch_s"] for f in FUSIONS},
        "binary (intermediate)": results["intermediate"]["epoch_s"],
    }
    serial = sum(PROTOCOL_RUNS[f] * PAPER_EPOCHS * epoch_s[f] for f in PROTOCOL_RUNS)
    print(f"the 50-run protocol at {PAPER_EPOCHS} epochs a run, one run at a time: {serial / 3600:.1f} h (upper bound)")
    xae_epochs = compose(["model=xae"]).trainer.max_epochs
    print(f"the follow-up's protocol (XAE, 10 folds × 5 seeds, {xae_epochs} epochs a run), one run at a time: "
          f"{50 * xae_epochs * results['XAE']['epoch_s'] / 3600:.1f} h")  # fmt: skip
    if k > 1:
        alone = concurrent(overrides, epochs, 1)
        together = concurrent(overrides, epochs, k)
        print(f"throughput with {k} runs at once: {k * alone / together:.2f}× one run at a time")


if __name__ == "__main__":
    main(sys.argv[1:])
