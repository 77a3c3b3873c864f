"""Training throughput of the 2023 model, IAE and XAE through the full training path, beside the XAE code's
own modules in a plain loop — measured in one run, on this machine.

    python benchmarks/bench_models.py [--steps N] [--reference PYTHONPATH] [--only LABEL] [Hydra overrides]

Ours: each model built as `python train.py model=<name>` builds it (`addressee.training.build`: datamodule,
LightningModule with its input transform and its optimiser groups) and trained by a real Lightning
`Trainer` on the synthetic corpus — the augmentation, the data loading and the optimisers' steps
included; a step's time is the median over N steps after 3 warm-up ones. sequences/s = batch / step.

Theirs (`--reference`): the XAE code's modules (its `XAE/BASE/models.py` and timm's VisionTransformer,
with XAE's sizes) trained in a plain loop — forward, NLL loss, backward, their four optimisers (RMSprop ×
3, Adam) — on random tensors already in memory (no augmentation, no loading), fp32 and under bf16
autocast. `--reference` is the PYTHONPATH that imports `XAE` and `timm` (timm needs torchvision; a stub
module standing in for it is enough). Nothing of theirs is part of this project: point it at your copy.

From the XAE step time it extrapolates one fold (8 epochs over the fold's training sequences) and the
follow-up paper's protocol (10 folds × 5 seeds): one run at a time on every thread, and in the layout
`sweep=xae_protocol` runs (`--jobs`, default its `hydra.launcher.n_jobs`: that many runs at once, each
on cpu_count // jobs threads, timed as that many processes stepping at once: each warms up, then waits
for the others, so that their timed steps run side by side and none is timed beside another's start-up).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import os
import statistics
import subprocess
import sys
import time
import warnings
from pathlib import Path

import lightning as L
import torch

from addressee.config import compose
from addressee.training.build import has_fast_bf16

sys.path.insert(0, str(Path(__file__).parent))
from bench_train import StepTimer, fit_steps  # noqa: E402

#: (label, train.py overrides): the models as train.py runs them; fp32 unless the row says bf16.
MODELS = (
    ("2023 intermediate (fp32)", ["model=paper2023", "fusion=intermediate"]),
    ("IAE (fp32)", ["model=iae"]),
    ("XAE (fp32)", ["model=xae"]),
    ("XAE (bf16 autocast)", ["model=xae", "trainer.precision=bf16-mixed"]),
)

#: The plain loop over the XAE code's modules, run in its own interpreter with `--reference` on its path:
#: XAE (timm's ViT, the pose MLP, the face-versus-pose attention, the recurrent attention; four optimisers)
#: or IAE (the "large" face CNN, the pose MLP, a GRU; three optimisers), with the sizes and rates of
#: conf/model/xae.yaml and conf/model/iae.yaml.
REFERENCE_LOOP = r"""
import json, statistics, sys, time
import torch
from torch import nn
from XAE.BASE.models import FaceModel, FusionModelGRU, PoseModel, RecurrentAttentionGRU, SelfAttention

torch.set_num_threads(int(sys.argv[1]))
steps, autocast, model = int(sys.argv[2]), sys.argv[3] == "bf16", sys.argv[4]
torch.manual_seed(0)
b, t = 16, 10
if model == "xae":
    from timm.models.vision_transformer import VisionTransformer

    face = VisionTransformer(img_size=50, patch_size=4, in_chans=3, num_classes=185, embed_dim=42, depth=6, num_heads=6)
    pose = PoseModel(nn.Tanh, 73, 185)
    attention = SelfAttention(14, 185, 20, nn.ReLU)
    temporal = RecurrentAttentionGRU(t, b, "cpu", nn.Tanh, 3, 185, 20, 20, 81, True, True, use_pose=False)
    parts = [(face, torch.optim.RMSprop, 3.791e-5), (pose, torch.optim.RMSprop, 1.17708e-3),
             (attention, torch.optim.RMSprop, 1.85e-3), (temporal, torch.optim.Adam, 6.085e-5)]

    def forward(images, poses):
        return temporal(attention(face(images.reshape(b * t, 3, 50, 50)), pose(poses)))[0]
else:
    face = FaceModel("large", nn.Tanh, 256, 32, 0.2)
    pose = PoseModel(nn.Tanh, 32, 20)
    fusion = FusionModelGRU(nn.Tanh, 52, 32, 20, t, b, "cpu", 3, 0.2)
    parts = [(face, torch.optim.RMSprop, 1.8e-4), (pose, torch.optim.RMSprop, 1e-2), (fusion, torch.optim.Adam, 9e-5)]

    def forward(images, poses):
        return fusion(torch.cat((face(images), pose(poses)), 1))[0]
optimisers = [make(net.parameters(), lr=lr) for net, make, lr in parts]
images, poses = torch.randn(b, t, 3, 50, 50), torch.rand(b, t, 18, 3) * 2 - 1
labels = torch.randint(0, 3, (b,))
loss_fn = nn.NLLLoss()
times = []
for step in range(steps + 3):
    start = time.perf_counter()
    for o in optimisers:
        o.zero_grad()
    with torch.autocast("cpu", dtype=torch.bfloat16, enabled=autocast):
        loss = loss_fn(forward(images, poses).float(), labels)
    loss.backward()
    for o in optimisers:
        o.step()
    times.append(time.perf_counter() - start)
print(json.dumps({"step_s": statistics.median(times[3:]), "batch": b}))
"""


WARM_UP, TAIL = 3, 3  # steps before the timed ones; a concurrent worker's untimed steps after them


class Together(L.Callback):
    """A concurrent worker's barrier: after its warm-up it says "ready" on stdout and waits for a line on
    stdin, so that every worker's timed steps start at once (`concurrent_step`) rather than one worker's
    beside another's start-up; the wait is not timed."""

    def __init__(self, timer: StepTimer):
        self.timer = timer

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        if batch_idx == WARM_UP:
            print("ready", flush=True)
            sys.stdin.readline()
            self.timer.last = time.perf_counter()


def our_step(overrides: list[str], steps: int, together: bool = False) -> tuple[float, int, int]:
    """(median step seconds, batch size, training steps per epoch) of a model through train.py's pieces;
    the first 3 steps warm up. `together`: a concurrent worker's, timed from the barrier (`Together`) and
    stepping `TAIL` more untimed steps, so that the others' last timed steps still run beside its own."""
    more = TAIL if together else 0
    timer, cfg, dm = fit_steps(overrides, WARM_UP + steps + more, (lambda t: [Together(t)]) if together else None)
    timed = timer.times[WARM_UP : WARM_UP + steps]
    return statistics.median(timed), int(cfg.data.batch_size), len(dm.train_dataloader())


def protocol_jobs() -> int:
    """The runs `sweep=xae_protocol` trains at once (its `hydra.launcher.n_jobs`)."""
    from omegaconf import OmegaConf

    from addressee.paths import CONF_DIR

    return int(OmegaConf.load(CONF_DIR / "sweep" / "xae_protocol.yaml").hydra.launcher.n_jobs)


def concurrent_step(jobs: int, steps: int, overrides: list[str]) -> float:
    """The median XAE step (seconds) of `jobs` processes training at once, each on cpu_count // jobs
    threads, as the protocol's sweep runs them (joblib's workers). Each warms up, then waits until all
    have (`Together`): their timed steps run side by side, as two runs of the sweep do all through."""
    threads = str(max(1, (os.cpu_count() or 1) // jobs))
    command = [sys.executable, __file__, "--xae-step", "--steps", str(steps), "--threads", threads, *overrides]
    running = [subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True) for _ in range(jobs)]
    for process in running:  # each says "ready" after its warm-up (or ends, having failed)
        assert process.stdout is not None and process.stdin is not None
        while (line := process.stdout.readline()) and line.strip() != "ready":
            pass
    for process in running:
        assert process.stdin is not None
        with contextlib.suppress(BrokenPipeError):  # (one that failed has closed its end)
            process.stdin.write("go\n")
            process.stdin.flush()
    outputs = [process.communicate()[0] for process in running]
    if any(process.returncode for process in running):
        raise SystemExit("a concurrent XAE step measurement failed")
    return statistics.median(float(json.loads(out.strip().splitlines()[-1])["step_s"]) for out in outputs)


def reference_step(path: str, steps: int, precision: str, model: str = "xae") -> float:
    env = {**os.environ, "PYTHONPATH": path}
    threads = str(torch.get_num_threads())
    done = subprocess.run(
        [sys.executable, "-c", REFERENCE_LOOP, threads, str(steps), precision, model],
        capture_output=True, text=True, env=env, check=False,
    )  # fmt: skip
    if done.returncode:
        raise SystemExit(f"the reference loop failed: {done.stderr.strip().splitlines()[-1]}")
    return float(json.loads(done.stdout.strip().splitlines()[-1])["step_s"])


#: The rows timed against the XAE code's own modules, ours / theirs in turn: (label, train.py model, theirs).
COMPARED = (("XAE (fp32)", "xae"), ("IAE (fp32)", "iae"))


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=20, help="timed steps per model (after 3 warm-up ones)")
    parser.add_argument("--reference", default=None, help="PYTHONPATH that imports the XAE code and timm")
    parser.add_argument("--rounds", type=int, default=3, help="with --reference: ours and theirs in turn, N times")
    parser.add_argument("--only", default=None, help="time only the rows whose label contains this (e.g. XAE)")
    parser.add_argument("--threads", type=int, default=None, help="CPU threads for both sides (default: torch's)")
    parser.add_argument(
        "--jobs", type=int, default=None, help="runs at once in the protocol's layout (default: the sweep's)"
    )
    parser.add_argument("--xae-step", action="store_true", help=argparse.SUPPRESS)  # concurrent_step's workers
    args, overrides = parser.parse_known_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    logging.getLogger("lightning.pytorch").setLevel(logging.WARNING)
    warnings.filterwarnings("ignore")
    if args.xae_step:  # one worker of concurrent_step: the XAE step alone, as JSON
        print(json.dumps({"step_s": our_step([*overrides, "model=xae"], args.steps, together=True)[0]}))
        return
    print(f"{torch.get_num_threads()} CPU threads, torch {torch.__version__}; sequences/s = batch / median step")
    rows = {}
    xae_step, xae_epoch = None, 0
    for label, model in MODELS:
        if args.only and args.only not in label:
            continue
        if "bf16" in label and not has_fast_bf16():
            print(f"  ours   {label:<26} not timed: this CPU has no fast bf16 (no AVX-512; docs/training.md)")
            continue
        step, batch, per_epoch = our_step([*overrides, *model], args.steps)
        rows[label] = batch / step
        print(f"  ours   {label:<26} step {1000 * step:7.1f} ms  batch {batch:>2}  {batch / step:6.1f} sequences/s")
        if label == "XAE (fp32)":
            xae_step, xae_epoch = step, per_epoch
    if not args.reference:
        print("  theirs: not measured (give --reference PYTHONPATH to time the XAE code's own modules)")
    for label, model in COMPARED if args.reference else ():
        if label not in rows:
            continue
        for precision in ("fp32", "bf16") if model == "xae" and has_fast_bf16() else ("fp32",):
            step = reference_step(args.reference, args.steps, precision, model)
            print(f"  theirs {model.upper()} modules, plain loop ({precision:<4})  step {1000 * step:7.1f} ms  "
                  f"batch 16  {16 / step:6.1f} sequences/s")  # fmt: skip
        ratios = []  # the machine's noise: ours and theirs in turn, the median of the rounds' ratios
        for _ in range(args.rounds):
            ours = our_step([*overrides, f"model={model}"], args.steps)[0]
            theirs = reference_step(args.reference, args.steps, "fp32", model)
            ratios.append(theirs / ours)
            print(f"  round: ours {model.upper()} {16 / ours:5.1f}, theirs {16 / theirs:5.1f} sequences/s → "
                  f"{theirs / ours:.2f}×")  # fmt: skip
        if not ratios:
            continue
        print(f"  {model.upper()} through our full training path / their plain loop (fp32), median of "
              f"{len(ratios)} rounds in turn: {statistics.median(ratios):.2f}×")  # fmt: skip
    if xae_step is None:
        return
    epochs = compose(["model=xae"]).trainer.max_epochs
    fold_s = xae_step * xae_epoch * epochs
    print(f"  one XAE fold (estimated): {xae_epoch} steps × {epochs} epochs × {1000 * xae_step:.0f} ms = "
          f"{fold_s / 60:.1f} min; the 10 × 5 protocol: {50 * fold_s / 3600:.1f} h (testing not included)")  # fmt: skip
    jobs = args.jobs or protocol_jobs()
    if jobs > 1:
        step = concurrent_step(jobs, args.steps, overrides)
        layout_s = step * xae_epoch * epochs / jobs
        threads = max(1, (os.cpu_count() or 1) // jobs)
        print(f"  in the sweep's layout, {jobs} runs at once on {threads} thread(s) each: a step {1000 * step:.0f} ms, "
              f"a fold every {layout_s / 60:.1f} min; one seed's 10 folds {10 * layout_s / 60:.0f} min, "
              f"the protocol {50 * layout_s / 3600:.1f} h ({fold_s / layout_s:.2f}× one run at a time; "
              "testing not included)")  # fmt: skip


if __name__ == "__main__":
    main(sys.argv[1:])
