"""Export figures: sizes, parity, int8 agreement and single-thread latency, ONNX Runtime vs PyTorch.

    python benchmarks/bench_export.py --run RUN [--fold 0] [--repeats 30]      (make bench)

`RUN` is a trained run folder (the quickstart's: `make train`; without one, the paper's network with
seeded random weights, where agreement says nothing). The run is exported fp32 and int8, and:
- the test sequences of its fold (from the run's own data config) go through PyTorch, ONNX fp32 and
  ONNX int8: max |Δ log-probability|, arg-max agreement, weighted F1 of each;
- per-frame encoding and per-window decision, median ms at 1 thread, PyTorch vs ONNX Runtime fp32/int8.
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from omegaconf import OmegaConf
from timing import median_ms

from addressee.evaluation.metrics import f1_weighted
from addressee.models.loading import load_network, untrained_run
from addressee.models.split import SequenceModel, split_network
from addressee.serving.export_writer import export
from addressee.serving.runtime import OnnxPart
from addressee.training.build import build_datamodule


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--run", type=Path)
    parser.add_argument("--repeats", type=int, default=30)
    args = parser.parse_args()
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        run = args.run or untrained_run(tmp / "run", "intermediate")
        model = load_network(run)
        exports = {}
        for name, quantize in (("fp32", None), ("int8", "int8")):
            start = time.perf_counter()
            exports[name] = export(run, tmp / name, quantize=quantize)
            rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**10
            sizes = ", ".join(f"{g} {b / 2**20:.1f} MB" for g, b in exports[name]["bytes"].items())
            print(f"export {name}: {time.perf_counter() - start:.1f} s; {sizes}; peak RSS so far {rss:.0f} MB")
            parity = ", ".join(f"{g} {d:.2g}" for g, d in exports[name]["max_abs_difference_vs_pytorch"].items())
            print(f"  max |exported − PyTorch| on random inputs: {parity}")

        cfg = model.run.cfg.copy()
        OmegaConf.update(cfg, "data.num_workers", 0)
        datamodule = build_datamodule(cfg, quiet=True)
        datamodule.setup("test")
        test = datamodule.sets["test"]
        faces, poses = test.faces.numpy(), test.poses.numpy()
        labels = pd.Series(np.asarray(model.classes)[test.labels.numpy()])
        whole = SequenceModel(model).eval()
        with torch.inference_mode():
            reference = torch.cat(
                [
                    whole(torch.from_numpy(faces[i : i + 10]), torch.from_numpy(poses[i : i + 10]))
                    for i in range(0, len(faces), 10)
                ]
            ).numpy()
        print(f"test sequences of fold {cfg.fold}: {len(faces)}")
        f1_torch = f1_weighted(labels, pd.Series(np.asarray(model.classes)[reference.argmax(1)]), model.classes)
        print(f"  PyTorch: weighted F1 {f1_torch:.4f}")
        for name in exports:
            part = OnnxPart(tmp / name / "sequence.onnx", threads=2)
            got = np.concatenate([part(torch.from_numpy(faces[i : i + 10]), torch.from_numpy(poses[i : i + 10])).numpy()
                                  for i in range(0, len(faces), 10)])  # fmt: skip
            agree = float((got.argmax(1) == reference.argmax(1)).mean())
            f1 = f1_weighted(labels, pd.Series(np.asarray(model.classes)[got.argmax(1)]), model.classes)
            print(
                f"  ONNX {name}: max |Δ log-prob| {np.abs(got - reference).max():.2g}, arg-max agrees on "
                f"{agree:.1%}, weighted F1 {f1:.4f} ({f1 - f1_torch:+.4f})"
            )

        print("single-thread latency, median ms: per-frame encoding / per-window decision")
        encoder, temporal = split_network(model)
        face, pose = torch.from_numpy(faces[:1, 0].copy()), torch.from_numpy(poses[:1, 0].copy())
        with torch.inference_mode():
            window = encoder(torch.from_numpy(faces[0]), torch.from_numpy(poses[0]))[None]
            print(
                f"  PyTorch fp32: {median_ms(lambda: encoder(face, pose), args.repeats):.2f} / "
                f"{median_ms(lambda: temporal(window), args.repeats):.2f}"
            )
        for name in exports:
            enc = OnnxPart(tmp / name / "frame_encoder.onnx", threads=1)
            dec = OnnxPart(tmp / name / "temporal.onnx", threads=1)
            print(
                f"  ONNX Runtime {name}: {median_ms(lambda e=enc: e(face, pose), args.repeats):.2f} / "
                f"{median_ms(lambda d=dec: d(window), args.repeats):.2f}"
            )


if __name__ == "__main__":
    main()
