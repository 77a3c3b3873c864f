"""MediaPipe pose estimation throughput (`pose.source=mediapipe`): frames/s and ms per detector pass.

    python benchmarks/bench_mediapipe.py [--frames 100] [--video VIDEO]      (make bench, when `make mediapipe` was run)

Two inputs, because the cost depends on how many people a frame yields (one pass per person found plus
one that finds nobody, at most `max_people`): frames spread over slot00 of the raw synthetic recording
(where MediaPipe finds few people, README) and a frame of two photographed people (two copies of
matplotlib's portrait sample side by side), where both are found. Frames are decoded before timing.

With `--video` (a video of several people, e.g. OpenPose's examples/media/video.avi): both finders
(`pose.mediapipe.finder`) on its frames at 12.5 Hz resized to 640×480, in time order, for `max_people`
1 to 4: ms a frame (median, 95th percentile) and the people found, so the cost of each person more.
"""

from __future__ import annotations

import argparse
import time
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


def video_frames(path: str, count: int) -> list[tuple[float, np.ndarray]]:
    """Up to `count` (time ms, frame) of the video at 12.5 Hz, resized to 640×480."""
    capture = cv2.VideoCapture(path)
    fps = capture.get(cv2.CAP_PROP_FPS) or 25.0
    frames, k, next_ms = [], 0, 0.0
    while len(frames) < count:
        ok, image = capture.read()
        if not ok:
            break
        if 1000.0 * k / fps >= next_ms:
            frames.append((1000.0 * k / fps, cv2.resize(image, (640, 480), interpolation=cv2.INTER_AREA)))
            next_ms += 80.0
        k += 1
    capture.release()
    return frames


def per_person(path: str, count: int) -> None:
    frames = video_frames(path, count)
    print(f"mediapipe on {len(frames)} frames of {path} at 12.5 Hz, 640×480: ms a frame (p50 / p95), people found")
    for finder in ("passes", "landmarker"):
        for max_people in (1, 2, 3, 4):
            estimator = MediaPipePose(max_people=max_people, finder=finder)
            estimator(frames[0][1], frames[0][0])  # warm-up: the graph is built on its first frame
            times, found = [], []
            for time_ms, image in frames[1:]:
                start = time.perf_counter()
                found.append(len(estimator(image, time_ms)))
                times.append(1000 * (time.perf_counter() - start))
            estimator.close()
            p50, p95 = np.percentile(times, [50, 95])
            people = f"{np.mean(found):.2f} people a frame"
            print(f"  {finder:<11} max_people {max_people}: {p50:6.1f} / {p95:6.1f} ms, {people}")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--video", help="a video of several people: the finders' cost per person")
    args = parser.parse_args()
    measure("synthetic frames", synthetic_frames(args.frames))
    measure("two photographed people", [two_people_frame()] * max(1, args.frames // 4))
    if args.video:
        per_person(args.video, args.frames)


if __name__ == "__main__":
    main()
