"""Explanation figures: the sanity checks' numbers and the cost of explaining a run.

    python benchmarks/bench_explain.py [--run RUN] [--sequences 8]      (make bench)

1. Planted cue (addressee/evaluation/sanity.py): the tests' tiny synthetic corpus made pose-only and
   face-only informative, intermediate fusion trained briefly on each; test F1 and the face / pose
   share per true class of the held-out fold's sequences.
2. Model randomisation: Spearman's ρ between the trained network's attributions and those of the
   same architecture re-initialised (three seeds): face saliency (face-informative model), keypoint
   importance over the detected joints (pose-informative model). Two references beside them: ρ between
   two re-initialised networks, and ρ of integrated gradients summed per joint, the keypoint method that
   was tried first and rejected.
3. With --run: seconds per test sequence of `attribute` on that run (the quickstart's: `make train`).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from captum.attr import IntegratedGradients

from addressee.config import compose
from addressee.data.store import SequenceStore
from addressee.data.synthetic import SyntheticConfig, synthetic_store
from addressee.evaluation.attribution import attribute
from addressee.evaluation.explanations import default_options, explain_network
from addressee.evaluation.sanity import PLANTED_TRAINING, RESEEDS, planted_cue_store, rank_correlation
from addressee.models import build_model
from addressee.models.loading import load_network
from addressee.training.build import build_datamodule
from addressee.training.run import train

TINY = SyntheticConfig(seed=0, scale=0.15, n_slots=3)  # the tests' corpus (tests/conftest.py)


def ig_per_joint(net, faces, poses, steps: int = 8) -> np.ndarray:
    """The rejected keypoint importance: |integrated gradients| of the pose input summed per joint."""
    face, pose = net.eval_transform()(faces, poses)
    with torch.no_grad():
        target = net(face, pose).argmax(1)
    ig = IntegratedGradients(lambda p, f: net(f, p)).attribute(
        pose, baselines=0.0, target=target, n_steps=steps, additional_forward_args=(face,)
    )  # the face is expanded along the integration path with the pose
    joints = ig.detach().abs()[:, :, 0].sum(dim=(1, 3))
    return (joints / joints.sum(1, keepdim=True)).numpy()


def fresh(net, seed: int):
    torch.manual_seed(seed)
    return build_model(net.name, net.head_name, image_size=net.face_encoder.image_size).eval()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--run", type=Path)
    parser.add_argument("--sequences", type=int, default=8)
    args = parser.parse_args()
    options = default_options({"steps": 8})
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        source = synthetic_store(TINY, cache=tmp / "cache", quiet=True)
        nets, stores = {}, {}
        print("planted cue: intermediate fusion, " + " ".join(PLANTED_TRAINING))
        for informative in ("pose", "face"):
            store = planted_cue_store(source, tmp / f"{informative}_store", informative)
            run = tmp / f"{informative}_run"
            cfg = compose(["data=store", f"data.path={store}", *PLANTED_TRAINING, f"output_dir={run}"])
            start = time.perf_counter()
            scores = train(cfg)
            trained = time.perf_counter() - start
            nets[informative], stores[informative] = load_network(run), store
            table = pd.read_csv(explain_run(nets[informative], cfg, options, tmp / f"{informative}_explain"))
            shares = table.groupby("label")["face_share"].mean()
            print(
                f"  only the {informative} informative: test F1 {scores['test/sequence/f1_weighted']:.3f} "
                f"(trained in {trained:.0f} s), {len(table)} test sequences, "
                f"face share {table['face_share'].mean():.3f} / pose share {table['pose_share'].mean():.3f}; "
                "face share per class: " + ", ".join(f"{c} {v:.3f}" for c, v in shares.items())
            )
        print("model randomisation (Spearman ρ, mean over 24 sequences; trained vs re-initialised, seeds 1, 2, 3):")
        faces, poses = map(torch.from_numpy, SequenceStore(stores["face"]).take(np.arange(0, 72, 3)))
        trained = attribute(nets["face"], faces, poses, steps=8).saliency
        randoms = [attribute(fresh(nets["face"], s), faces, poses, steps=8).saliency for s in (*RESEEDS, 11)]
        rho = [np.nanmean(rank_correlation(trained, r)) for r in randoms[:-1]]
        base = [np.nanmean(rank_correlation(randoms[-1], r)) for r in randoms[:-1]]
        print(f"  face saliency (IG):           trained {fmt(rho)}; two random networks {fmt(base)}")
        faces, poses = map(torch.from_numpy, SequenceStore(stores["pose"]).take(np.arange(0, 72, 3)))
        detected = (poses[..., 2] > 0).any(1).numpy()
        net = nets["pose"]
        trained = attribute(net, faces, poses, steps=8).keypoints
        randoms = [attribute(fresh(net, s), faces, poses, steps=8).keypoints for s in (*RESEEDS, 11)]
        rho = [np.nanmean(rank_correlation(trained, r, detected)) for r in randoms[:-1]]
        base = [np.nanmean(rank_correlation(randoms[-1], r, detected)) for r in randoms[:-1]]
        print(f"  keypoints (occlusion):        trained {fmt(rho)}; two random networks {fmt(base)}")
        wrists = [k[:, [4, 7]].sum(1).mean() for k in (trained, *randoms[:-1])]
        print(f"    planted wrists' share: trained {wrists[0]:.3f}, re-initialised {fmt(wrists[1:])}")
        ig = ig_per_joint(net, faces, poses)
        rho = [np.nanmean(rank_correlation(ig, ig_per_joint(fresh(net, s), faces, poses), detected)) for s in RESEEDS]
        print(f"  keypoints (IG per joint, rejected): trained {fmt(rho)}")
    if args.run:
        model = load_network(args.run)
        datamodule = build_datamodule(model.run.cfg)
        datamodule.setup("test")
        test = datamodule.sets["test"]
        n = min(args.sequences, len(test))
        for steps in (8, 32):
            start = time.perf_counter()
            for i in range(0, n, 4):
                attribute(model, test.faces[i : min(i + 4, n)], test.poses[i : min(i + 4, n)], steps=steps)
            seconds = (time.perf_counter() - start) / n
            total = seconds * len(test) / 60
            threads = torch.get_num_threads()
            print(f"explain {args.run.name}: {seconds:.2f} s per test sequence at steps={steps} "
                  f"({threads} threads; its fold's {len(test)} sequences ≈ {total:.1f} min)")  # fmt: skip


def explain_run(net, cfg, options, out: Path) -> Path:
    explain_network(net, cfg, options, out, net.title)
    return out / "explain.csv"


def fmt(values) -> str:
    return "[" + ", ".join(f"{v:.3f}" for v in values) + "]"


if __name__ == "__main__":
    main()
