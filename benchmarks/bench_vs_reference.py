"""Training throughput per fusion: ours in fp32, ours on the CPU fast path, and the paper's reference
implementation's own training loop on the same corpus.

    python benchmarks/bench_vs_reference.py                                  ours only
    python benchmarks/bench_vs_reference.py --reference CHECKOUT --reference-python PYTHON

Ours: each fusion trained as `python train.py` trains it (`bench_train.run_steps`: the real datamodule,
module and Lightning Trainer), `trainer=cpu` (fp32, the paper preset) and `trainer=cpu_fast` (bf16
mixed precision, channels-last).
The reference: the synthetic corpus is exported to its `dataset_slots/` layout
(`addressee.data.reference.export_reference`, GROUP left out for its 3 classes) and a small driver,
written to a temporary folder at run time, imports the checkout's `B_TRAIN` modules and runs its own
`train()` — its argument dictionary, fold files (`data_loader_training`), datasets, models, optimisers
and loop — on fold 0 for one epoch cut to `--batches` batches (its evaluation phase gets none).
`PYTHON` needs the reference's imports: torch, torchvision, scikit-image, pandas, matplotlib.

Every figure counts data loading: a batch's time runs from the end of the previous batch to the end of
its own optimiser step (a Lightning callback on our side, the driver's wrapper around the reference's
DataLoader on its side). Both sides use batches of 10 sequences and the same number of CPU threads.
The median batch after `--warmup` batches is one round's figure; rounds interleave the three (ours
fp32, ours fast, reference) per fusion, and the table gives the median over rounds.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
import warnings
from pathlib import Path

import torch
from bench_train import run_steps

from addressee.data.reference import export_reference
from addressee.data.synthetic import SyntheticConfig, synthetic_store
from addressee.models.assembly import FUSIONS

#: Our fusion → the reference's `--model` name (B_TRAIN/main_training.py).
REFERENCE_MODELS = {
    "intermediate": "cnn_lstm_mm",
    "late": "cnn_lstm_mm_latefusion",
    "face": "cnn_lstm_image",
    "pose": "cnn_lstm_pose",
}
REFERENCE_LABEL_FILE = "lstm_label_no_doubles_augmented_nogroup_3.csv"  # its name for the 3-class labels
SEQUENCES_PER_BATCH = 10  # ours: data.batch_size; the reference: n_seq (its batch is n_seq × seq_len frames)

# The driver is generated code that calls the reference; it reimplements none of it. Its only additions
# are the argument namespace main_training.py's parser would give (defaults, with the benchmark's
# paths, fold 0, one epoch) and a wrapper that stops the reference's own DataLoader after N batches and
# notes when each batch is asked for.
DRIVER = textwrap.dedent(
    '''
    import argparse, json, sys, time

    checkout, data_dir, models_dir, model, label_file, batches, threads, out = sys.argv[1:]
    sys.path.insert(0, checkout)
    import torch

    compiled_ops = True
    try:
        import torchvision
    except RuntimeError:
        # PyPI's torchvision is built for CUDA torch: beside a CPU torch its compiled detection ops
        # cannot load, and registering their meta kernels fails the import. The reference uses only
        # torchvision.transforms (Python on PIL images), so import torchvision without that step.
        import types

        for name in [m for m in sys.modules if m.startswith("torchvision")]:
            del sys.modules[name]
        sys.modules["torchvision._meta_registrations"] = types.ModuleType("torchvision._meta_registrations")
        import torchvision

        compiled_ops = False
    from B_TRAIN.loaders import data_loader_training
    from B_TRAIN.train import train
    from B_TRAIN.utils import create_paths, name_csv_files, read_arguments

    class FirstBatches:
        """The reference's DataLoader, stopped after `n` batches; `marks` are the times batches are asked for."""

        def __init__(self, loader, n):
            self.loader, self.n, self.dataset, self.marks = loader, n, loader.dataset, []

        def __iter__(self):
            batches = iter(self.loader)
            for _ in range(self.n):
                self.marks.append(time.perf_counter())
                batch = next(batches, None)
                if batch is None:
                    return
                yield batch
            self.marks.append(time.perf_counter())

    torch.set_num_threads(int(threads))
    args = argparse.Namespace(
        model=model, label_filename=label_file, data_dir=data_dir, models_dir=models_dir,
        class_names=["NAO", "PLEFT", "PRIGHT"], solo_audio=False, all_slots_training=False, slot_test=0,
        seq_len=10, n_seq=10, num_epochs=1, hidden_dim=512, layer_dim=1, learning_rate=0.001, patience=10,
        step_size=40, optimizer1="SGD_opt", optimizer2="Adam_opt", dict_dir="", training_complete=False,
    )
    d = create_paths(read_arguments(args))
    slot_folders, csv_training, test_filename = name_csv_files(d["data_dir"], d["slot_test"], d["training_complete"])
    loaders = data_loader_training(d, slot_folders, csv_training, test_filename)
    timed = FirstBatches(loaders["train"], int(batches))
    train(d, {"train": timed, "eval": FirstBatches(loaders["eval"], 0)})
    times = [b - a for a, b in zip(timed.marks, timed.marks[1:])]
    frames = len(loaders["train"].dataset)
    result = {
        "batch_s": times,
        "sequences_per_batch": d["n_seq"],
        "train_sequences": frames // d["seq_len"],
        "torchvision": torchvision.__version__,
        "torchvision_compiled_ops": compiled_ops,
    }
    with open(out, "w") as f:
        json.dump(result, f)
    '''
)


def ours(store: Path, fusion: str, trainer: str, batches: int, warmup: int) -> float:
    """Median seconds per batch of our training loop, data loading included."""
    overrides = ["data=store", f"data.path={store}", f"trainer={trainer}"]
    return statistics.median(run_steps(overrides, fusion, batches).times[warmup:])


class Reference:
    """The reference's training loop on an export of our corpus, one subprocess per measurement."""

    def __init__(self, checkout: Path, python: str, store: Path, work: Path):
        self.checkout, self.python, self.work = checkout.resolve(), python, work
        self.data_dir = work / "dataset_slots"
        written = export_reference(store, self.data_dir, REFERENCE_LABEL_FILE, ("ROBOT", "LEFT", "RIGHT"), quiet=True)
        self.sequences = sum(written.values())
        self.driver = work / "driver.py"
        self.driver.write_text(DRIVER)
        (work / "models").mkdir()  # beside dataset_slots/, never in it: the reference lists every folder there

    def batch_seconds(self, fusion: str, batches: int, warmup: int) -> tuple[float, dict]:
        out = self.work / f"{fusion}.json"
        command = [
            self.python,
            str(self.driver),
            str(self.checkout),
            str(self.data_dir),
            str(self.work / "models"),
            REFERENCE_MODELS[fusion],
            REFERENCE_LABEL_FILE,
            str(batches),
            str(torch.get_num_threads()),
            str(out),
        ]
        env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": str(self.checkout)}
        with open(self.work / f"{fusion}.log", "w") as log:  # the reference prints inside forward
            done = subprocess.run(command, cwd=self.work, env=env, stdout=log, stderr=subprocess.STDOUT)
        if done.returncode != 0:
            tail = (self.work / f"{fusion}.log").read_text().strip().splitlines()[-15:]
            sys.exit(f"the reference's training loop failed for {fusion} (exit {done.returncode}):\n" + "\n".join(tail))
        result = json.loads(out.read_text())
        times = result["batch_s"][warmup:]
        if not times:
            sys.exit(f"the reference's training split holds fewer than {warmup + 1} batches; raise --scale")
        return statistics.median(times), result


def commit() -> str:
    done = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True)
    return done.stdout.strip() + ("+local changes" if dirty.stdout.strip() else "")


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--reference", type=Path, help="a checkout of the reference implementation")
    parser.add_argument("--reference-python", default=sys.executable, help="a Python with the reference's imports")
    parser.add_argument("--scale", type=float, default=0.2, help="synthetic corpus scale (1.0 ≈ the paper's size)")
    parser.add_argument("--n-slots", type=int, default=10)
    parser.add_argument("--batches", type=int, default=8, help="batches per measurement")
    parser.add_argument("--warmup", type=int, default=3, help="leading batches left out of each median")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--fusions", nargs="+", default=list(FUSIONS), choices=list(FUSIONS))
    args = parser.parse_args(argv)
    if args.reference and not (args.reference / "B_TRAIN" / "train.py").is_file():
        sys.exit(f"{args.reference}: not a checkout of the reference implementation (no B_TRAIN/train.py)")
    logging.getLogger("lightning.pytorch").setLevel(logging.WARNING)
    warnings.filterwarnings("ignore", module="lightning")

    store = synthetic_store(SyntheticConfig(seed=0, scale=args.scale, n_slots=args.n_slots), quiet=True)
    print(
        f"{time.strftime('%Y-%m-%d')}, commit {commit()}, {torch.get_num_threads()} CPU threads, torch "
        f"{torch.__version__}; synthetic corpus scale {args.scale}, {args.n_slots} slots, fold 0; "
        f"{args.batches} batches of {SEQUENCES_PER_BATCH} sequences per measurement, median after "
        f"{args.warmup}, {args.rounds} rounds"
    )
    with tempfile.TemporaryDirectory() as work:
        reference = Reference(args.reference, args.reference_python, store, Path(work)) if args.reference else None
        if reference:
            print(f"reference {args.reference}: {reference.sequences} sequences exported (3 classes)")
        seconds: dict[tuple[str, str], list[float]] = {}
        for round_ in range(args.rounds):
            for fusion in args.fusions:
                for side in ("fp32", "fast", "reference") if reference else ("fp32", "fast"):
                    if side == "reference":
                        s, result = reference.batch_seconds(fusion, args.batches, args.warmup)
                        if not result["torchvision_compiled_ops"] and not any(k[1] == side for k in seconds):
                            print(f"  reference: torchvision {result['torchvision']} without its compiled ops")
                    else:
                        s = ours(store, fusion, "cpu" if side == "fp32" else "cpu_fast", args.batches, args.warmup)
                    seconds.setdefault((fusion, side), []).append(s)
                    print(f"  round {round_ + 1} {fusion:<13} {side:<9} {SEQUENCES_PER_BATCH / s:7.1f} sequences/s")
    rate = {key: SEQUENCES_PER_BATCH / statistics.median(times) for key, times in seconds.items()}
    columns = ["ours fp32", "ours fast"] + (["reference", "fp32/ref", "fast/ref"] if reference else []) + ["fast/fp32"]
    print("\nsequences/s (median of rounds)\n" + f"{'fusion':<13}" + "".join(f"{c:>11}" for c in columns))
    for fusion in args.fusions:
        fp32, fast = rate[fusion, "fp32"], rate[fusion, "fast"]
        cells = [f"{fp32:11.1f}", f"{fast:11.1f}"]
        if reference:
            ref = rate[fusion, "reference"]
            cells += [f"{ref:11.1f}", f"{fp32 / ref:10.2f}×", f"{fast / ref:10.2f}×"]
        print(f"{fusion:<13}" + "".join(cells) + f"{fast / fp32:10.2f}×")


if __name__ == "__main__":
    main(sys.argv[1:])
