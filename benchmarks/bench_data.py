"""Data-layer benchmark: start-up and throughput figures, printed, never asserted.

    python benchmarks/bench_data.py [--generation ROUNDS] [Hydra overrides]      (make bench)

1. opening a fold's datamodule from the cached store (generation, if the cache is cold, is timed apart);
2. the loader alone: uint8 crops and raw poses, batches of 10 sequences, as handed to the device;
3. loader + the model's input transform of a training batch (resize 50→160, invert, sharpness, normalise,
   pose shift; `addressee.models.transform`), here on the CPU — on a GPU this part runs there;
4. for the synthetic corpus: generating it in one process and in one worker process per core, in turn
   for ROUNDS rounds (default 2; 0 skips it), into temporary folders, and whether the stores are equal.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

import torch
from hydra.utils import instantiate

from addressee.config import compose
from addressee.data.datamodule import resolve_store, synthetic_config
from addressee.data.synthetic import generate
from addressee.data.synthetic.corpus import PARALLEL_FRAMES, expected_frames
from addressee.models.transform import InputTransform
from addressee.training.build import build_datamodule


def rate(loader, epochs: int, transform=None) -> tuple[float, int]:
    n, start = 0, time.perf_counter()
    for _ in range(epochs):
        for batch in loader:
            if transform is not None:
                transform(batch)
            n += len(batch["label"])
    return n / (time.perf_counter() - start), n


def files(root: Path) -> dict[Path, bytes]:
    return {p.relative_to(root): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def generation(data, rounds: int) -> None:
    """The corpus generated with jobs=1 and with the default number of workers, in turn."""
    config = synthetic_config(data.get("synthetic"), data.get("flip"))
    if expected_frames(config) < PARALLEL_FRAMES:
        print(f"generation: under {PARALLEL_FRAMES} frames this corpus is always made in one process; not timed")
        return
    times: dict[str, list[float]] = {"one process": [], "workers": []}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(rounds):
            for kind, jobs in (("one process", 1), ("workers", None)):
                start = time.perf_counter()
                generate(config, Path(tmp) / f"{r}-{kind}", quiet=True, jobs=jobs)
                times[kind].append(time.perf_counter() - start)
        same = all(files(Path(tmp) / f"{r}-workers") == files(Path(tmp) / "0-one process") for r in range(rounds))
    one, workers = (statistics.median(t) for t in times.values())
    rows = "; ".join(f"{k} " + ", ".join(f"{t:.1f}" for t in v) + " s" for k, v in times.items())
    print(f"generate the corpus ({expected_frames(config):,} frames), rounds in turn: {rows}")
    print(f"  one process / workers (medians): {one / workers:.2f}x; the same store byte for byte: {same}")


def main(argv: list[str]) -> None:
    rounds = 2
    if argv[:1] == ["--generation"]:
        rounds, argv = int(argv[1]), argv[2:]
    cfg = compose(argv)
    data = cfg.data
    start = time.perf_counter()
    root = resolve_store(data.source, data.path, data.get("synthetic"), data.get("flip"))
    print(f"store ready (generated if the cache was cold): {time.perf_counter() - start:.1f} s  [{root}]")

    start = time.perf_counter()
    dm = build_datamodule(cfg, quiet=True)
    dm.setup("fit")
    opened = time.perf_counter() - start
    sizes = {name: len(s) for name, s in dm.sets.items()}
    print(f"open fold {dm.fold} datamodule from the cached store: {opened:.2f} s  {sizes}")

    loader_rate, n = rate(dm.train_dataloader(), epochs=20)
    print(f"loader alone:               {loader_rate:10,.0f} sequences/s  ({n} sequences, uint8 crops + raw poses)")
    # three passes, median reported: this shared 2-core machine's speed drifts by tens of percent
    transform: InputTransform = instantiate(cfg.input).train()  # the model's own, as in a training step
    passes = [rate(dm.train_dataloader(), epochs=1, transform=lambda b: transform(b["faces"], b["poses"]))
              for _ in range(3)]  # fmt: skip
    aug_rate, n = sorted(passes)[1]
    spread = ", ".join(f"{r:,.0f}" for r, _ in passes)
    threads = torch.get_num_threads()
    print(
        f"loader + train augmentation:{aug_rate:10,.0f} sequences/s  "
        f"({n} sequences, {threads} CPU threads; passes: {spread})"
    )
    transform.eval()
    eval_rate, n = rate(dm.val_dataloader(), epochs=3, transform=lambda b: transform(b["faces"], b["poses"]))
    print(f"loader + eval transform:    {eval_rate:10,.0f} sequences/s  ({n} sequences)")
    print(f"loader alone / loader + train augmentation: {loader_rate / aug_rate:.0f}x")
    if data.source == "synthetic" and rounds:
        generation(data, rounds)


if __name__ == "__main__":
    main(sys.argv[1:])
