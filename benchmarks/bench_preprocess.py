"""Preprocessing throughput: everything but pose estimation — frames read from the video,
poses parsed, faces cropped, sequences built and written — in sampled frames per second.

    python benchmarks/bench_preprocess.py [--scale 0.25] [--n-slots 4] [--codec ffv1 mp4v]   (make bench)

Writes the raw synthetic corpus under outputs/cache/ once per codec — FFV1 (lossless, what the tests
use; slow to decode) and MPEG-4 (lossy, like a robot's recording) — then preprocesses it with jobs=1
and jobs=2. Decoding dominates, so the codec sets the figure.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from addressee.config import compose
from addressee.data.synthetic import SyntheticConfig
from addressee.data.synthetic.raw import write_raw_corpus
from addressee.paths import cache_dir
from addressee.preprocess.pipeline import preprocess


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--scale", type=float, default=0.25)
    parser.add_argument("--n-slots", type=int, default=4)
    parser.add_argument("--codec", nargs="+", default=["ffv1", "mp4v"], choices=["ffv1", "mp4v"])
    args = parser.parse_args()
    config = SyntheticConfig(scale=args.scale, n_slots=args.n_slots)
    for codec in args.codec:
        suffix = "" if codec == "ffv1" else f"-{codec}"
        raw = cache_dir() / f"raw-{config.key()}{suffix}"
        if not (raw / f"slot{args.n_slots - 1:02d}" / "utterances.csv").is_file():
            write_raw_corpus(config, raw, quiet=True, codec=codec)
        run(raw, codec)


def run(raw: Path, codec: str) -> None:
    for jobs in (1, 2):
        with tempfile.TemporaryDirectory() as tmp:
            cfg = compose(
                [f"corpus.root={raw}", f"output={Path(tmp) / 'store'}", "annotations.format=csv", f"jobs={jobs}"],
                config_name="preprocess",
            )
            summary = preprocess(cfg, quiet=True)
            total = summary["total"]
            rate = total["frames_read"] / summary["seconds"]
            print(
                f"preprocess {codec} jobs={jobs}: {total['frames_read']} sampled frames "
                f"({total['frames_decoded']} decoded, {total['seeks']} seeks) in {summary['seconds']:.1f} s "
                f"= {rate:.0f} sampled frames/s, "
                f"{total['frames_decoded'] / summary['seconds']:.0f} decoded frames/s"
            )


if __name__ == "__main__":
    main()
