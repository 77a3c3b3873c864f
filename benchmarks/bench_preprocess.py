"""Preprocessing throughput (issue 4): everything but pose estimation — frames read from the video,
poses parsed, faces cropped, sequences built and written — in sampled frames per second.

    python benchmarks/bench_preprocess.py [--scale 0.25] [--n-slots 4]      (make bench)

Writes a raw synthetic corpus under outputs/cache/ once, then preprocesses it with jobs=1 and jobs=2.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from addressee.config import compose
from addressee.data.synthetic import SyntheticConfig
from addressee.data.synthetic_raw import write_raw_corpus
from addressee.paths import cache_dir
from addressee.preprocess.pipeline import preprocess


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--scale", type=float, default=0.25)
    parser.add_argument("--n-slots", type=int, default=4)
    args = parser.parse_args()
    config = SyntheticConfig(scale=args.scale, n_slots=args.n_slots)
    raw = cache_dir() / f"raw-{config.key()}"
    if not (raw / f"slot{args.n_slots - 1:02d}" / "utterances.csv").is_file():
        write_raw_corpus(config, raw, quiet=True)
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
                f"preprocess jobs={jobs}: {total['frames_read']} sampled frames ({total['frames_decoded']} decoded) "
                f"in {summary['seconds']:.1f} s = {rate:.0f} sampled frames/s, "
                f"{total['frames_decoded'] / summary['seconds']:.0f} decoded frames/s"
            )


if __name__ == "__main__":
    main()
