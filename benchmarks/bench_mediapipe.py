"""MediaPipe pose estimation throughput (`pose.source=mediapipe`): frames/s and ms per detector pass.

    python benchmarks/bench_mediapipe.py [--frames 100]      (make bench, when `make mediapipe` was run)

Two inputs, because the cost depends on how many people a frame yields (one pass per person found plus
one that finds nobody, at most `max_people`): frames spread over slot00 of the raw synthetic recording
(where MediaPipe finds few people, README) and a frame of two photographed people (two copies of
matplotlib's portrait sample side by side), where both are found. Frames are decoded before timing.
"""

from __future__ import annotations

import argparse
from collections import Counter

import cv2
import numpy as np
from matplotlib import cbook

from addressee.data.synthetic import HEIGHT, WIDTH, SyntheticConfig
from addressee.data.synthetic.raw import write_raw_corpus
from addressee.paths import cache_dir
from addressee.perception.vision.mediapipe import MediaPipePose
from addressee.perception.vision.video import VideoReader


def synthetic_frames(count: int) -> list[np.ndarray]:
    """`count` frames evenly spread over slot00 of the recording bench_preprocess.py uses (cached)."""
    config = SyntheticConfig(scale=0.25, n_slots=4)
    raw = cache_dir() / f"raw-{config.key()}"
    if not (raw / f"slot{config.n_slots - 1:02d}" / "utterances.csv").is_file():
        write_raw_corpus(config, raw, quiet=True)
    video = VideoReader(raw / "slot00" / "naovideo.avi")
    frames = [video.frame(int(k)) for k in np.linspace(0, video.frame_count - 1, count)]
    video.close()
    return frames


def two_people_frame() -> np.ndarray:
    portrait = cv2.imread(str(cbook.get_sample_data("grace_hopper.jpg", asfileobj=False)))
    half = cv2.resize(portrait, (400, HEIGHT))[:, : WIDTH // 2]
    return np.concatenate([half, half], axis=1)


def measure(name: str, frames: list[np.ndarray]) -> None:
    estimator = MediaPipePose()
    estimator(frames[0])  # warm-up: the first pass builds MediaPipe's graph
    estimator.frames = estimator.passes = 0
    estimator.seconds = 0.0
    found = Counter(len(estimator(frame)) for frame in frames)
    estimator.close()
    print(
        f"mediapipe {name}: {estimator.frames} frames in {estimator.seconds:.1f} s = "
        f"{estimator.frames / estimator.seconds:.1f} frames/s, {estimator.passes} passes = "
        f"{1000 * estimator.seconds / estimator.passes:.1f} ms a pass; people found per frame: "
        + ", ".join(f"{n}: {found[n]}" for n in sorted(found))
    )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--frames", type=int, default=100)
    args = parser.parse_args()
    measure("synthetic frames", synthetic_frames(args.frames))
    measure("two photographed people", [two_people_frame()] * max(1, args.frames // 4))


if __name__ == "__main__":
    main()
