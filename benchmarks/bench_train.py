"""Training cost per fusion on this machine (issue 3): one step (10 sequences) and one epoch.

    python benchmarks/bench_train.py [--epoch] [Hydra overrides]      (make bench)

A step is timed as the median of 5 real optimisation steps (two optimisers, after 1 warm-up) on
batches of the configured corpus, including the on-device transform. The epoch time is measured by
running a full training epoch when `--epoch` is given (minutes per face model on a CPU), otherwise
estimated as steps-per-epoch × step time, and printed as such.
"""

from __future__ import annotations

import statistics
import sys
import time

import torch
import torch.nn.functional as F
from hydra.utils import instantiate

from addressee.config import compose, datamodule_kwargs
from addressee.data.datamodule import AddresseeDataModule
from addressee.models import FUSIONS, build_model
from addressee.models.module import AddresseeModule


def main(argv: list[str]) -> None:
    full_epoch = "--epoch" in argv
    cfg = compose([a for a in argv if a != "--epoch"])
    dm = AddresseeDataModule(**datamodule_kwargs(cfg.data), quiet=True)
    dm.setup("fit")
    steps_per_epoch = len(dm.train_dataloader())
    print(f"{torch.get_num_threads()} CPU threads, {steps_per_epoch} steps per epoch (fold {dm.fold})")
    for fusion in FUSIONS:
        torch.manual_seed(0)
        net = build_model(fusion, cfg.head.name)
        module = AddresseeModule(net, instantiate(cfg.optim.face), instantiate(cfg.optim.other))
        optimizers = module.configure_optimizers()

        def step(batch, net=net, module=module, optimizers=optimizers):
            batch = dm.device_transform(batch, train=True)
            for opt in optimizers:
                opt.zero_grad()
            loss = F.nll_loss(net(*module._inputs(batch)), batch["label"])
            loss.backward()
            for opt in optimizers:
                opt.step()

        loader = iter(dm.train_dataloader())
        times = []
        for i in range(6):
            batch = next(loader)
            start = time.perf_counter()
            step(batch)
            if i:
                times.append(time.perf_counter() - start)
        step_s = statistics.median(times)
        if full_epoch:
            start = time.perf_counter()
            for batch in dm.train_dataloader():
                step(batch)
            epoch = f"{time.perf_counter() - start:7.0f} s measured"
        else:
            epoch = f"{step_s * steps_per_epoch:7.0f} s estimated"
        print(f"{fusion:<13} step {step_s:6.2f} s ({10 / step_s:5.1f} sequences/s)   epoch {epoch}")


if __name__ == "__main__":
    main(sys.argv[1:])
