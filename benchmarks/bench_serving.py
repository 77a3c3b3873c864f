"""Serving latency and real-time factor (`StreamingEstimator`, `python -m addressee.estimate`).

    python benchmarks/bench_serving.py [--run RUN] [--video VIDEO] [--repeats 40]      (make bench)

1. Per-frame encoding (face CNN + pose CNN, input transform included) and the decision after a window's
   10th frame (the temporal part only), median ms over `--repeats` calls after warm-up, for each fusion,
   with 1 and 2 torch threads. Weights do not change the cost: seeded random ones unless `--run`.
2. MediaPipe pose estimation per 640×480 frame (when `make mediapipe` was run).
3. The real-time factor of the whole command (decoding, poses, estimator, annotated MP4): on a synthetic
   recording with its OpenPose JSON, and with MediaPipe on `--video` resized to 640×480 (any video of
   people; without one, the synthetic recording, where MediaPipe finds few people). With each, the median,
   95th percentile and maximum of a frame's whole work on the loop's thread and of each stage's calls
   (estimate's `per_frame_ms` and `stage_ms`).
4. With speech: `--talking CLIP [CLIP]`, real videos with their own sound, through `estimate` with
   MediaPipe and who speaks found from the sound and the mouths (the live path, 1 torch thread). Two
   clips are put side by side (each 480 px high, the first one's sound): two real people in view, one
   talking. Without `--talking`, video-retalking's talking heads 2.mp4 and 3.mp4 where
   `benchmarks/calibrate_mouth.py` keeps them (outputs/media/video-retalking/), when they are there.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import io
import tempfile
from pathlib import Path

import cv2
import numpy as np
import torch
from timing import median_ms

from addressee.config import compose
from addressee.data.synthetic import SyntheticConfig
from addressee.data.synthetic.audio_files import mux_audio
from addressee.data.synthetic.raw import write_raw_corpus
from addressee.models import build_model
from addressee.models.loading import untrained_run
from addressee.models.split import split_network
from addressee.paths import PROJECT_DIR, cache_dir
from addressee.perception.audio.track import read_audio
from addressee.serving.cli import estimate

FUSIONS = ("intermediate", "late", "face", "pose")
FINDERS = ("passes", "landmarker")
TALKING = [PROJECT_DIR / "outputs" / "media" / "video-retalking" / name for name in ("2.mp4", "3.mp4")]


def latency(repeats: int) -> None:
    print("per-frame encoding and decision, median ms (paper's networks, 160×160 faces)")
    print(f"  {'fusion':<14}{'threads':>8}{'encode/frame':>14}{'decide/window':>15}")
    face = torch.randint(0, 256, (1, 50, 50, 3), dtype=torch.uint8)
    pose = torch.rand(1, 18, 3) * 2 - 1
    for fusion in FUSIONS:
        torch.manual_seed(0)
        encoder, temporal = split_network(build_model(fusion, "three_class").eval())
        with torch.inference_mode():
            window = encoder(face, pose).expand(10, -1)[None].clone()
            for threads in (1, 2):
                torch.set_num_threads(threads)
                encode = median_ms(lambda e=encoder: e(face, pose), repeats)
                decide = median_ms(lambda t=temporal, w=window: t(w), repeats)
                print(f"  {fusion:<14}{threads:>8}{encode:>14.2f}{decide:>15.2f}")
    torch.set_num_threads(2)


def mediapipe_latency(image: np.ndarray, repeats: int) -> None:
    try:
        from addressee.perception.vision.mediapipe import MediaPipePose

        poses = MediaPipePose()
    except Exception as err:  # not installed: say so, measure the rest
        print(f"mediapipe: skipped ({err})")
        return
    found = len(poses(image))
    ms = median_ms(lambda: poses(image), repeats)  # MediaPipe runs its own threads: torch's setting is not theirs
    print(f"mediapipe pose estimation per 640×480 frame ({found} people found, {poses.passes} passes): {ms:.1f} ms")
    poses.close()


def resized(video: Path, out: Path, max_seconds: float) -> Path:
    """`video` resized to 640×480 (MPEG-4), at most `max_seconds` of it."""
    capture = cv2.VideoCapture(str(video))
    fps = capture.get(cv2.CAP_PROP_FPS) or 25.0
    writer = cv2.VideoWriter(str(out), cv2.VideoWriter_fourcc(*"mp4v"), fps, (640, 480))
    for _ in range(int(max_seconds * fps)):
        ok, image = capture.read()
        if not ok:
            break
        writer.write(cv2.resize(image, (640, 480), interpolation=cv2.INTER_AREA))
    writer.release()
    return out


def real_time(run: Path, slot: Path, video: Path | None, tmp: Path, seconds: float) -> None:
    print("real-time factor of python -m addressee.estimate (video seconds / wall seconds; ≥ 1 keeps up)")
    jobs = [("openpose JSON, synthetic 640×480 recording", slot / "naovideo.avi", [f"pose.dir={slot / 'openpose'}",
             f"utterances={slot / 'utterances.csv'}"])]  # fmt: skip
    mediapipe_video = resized(video, tmp / "people.mp4", seconds) if video else slot / "naovideo.avi"
    what = f"{video.name} resized to 640×480" if video else "the synthetic recording (few people found)"
    if importlib.util.find_spec("mediapipe") is not None:
        for finder in FINDERS:  # one person a pass with masking, or several a pass, tracked (docs/serving.md)
            extra = ["pose.source=mediapipe", "speaker=left", f"pose.mediapipe.finder={finder}"]
            jobs.append((f"mediapipe ({finder}), {what}", mediapipe_video, extra))
    else:
        print("  mediapipe: skipped (not installed: make mediapipe)")
    for name, path, extra in jobs:
        for threads in (1, 2):
            out = tmp / f"out-{threads}"
            cfg = compose(
                [f"run={run}", f"video={path}", f"out={out}", f"threads={threads}", f"max_seconds={seconds}",
                 "progress=false", *extra],
                "estimate",
            )  # fmt: skip
            with contextlib.redirect_stdout(io.StringIO()):  # its own report: the line below is enough
                summary = estimate(cfg)
            report(f"{name}, {threads} thread(s)", summary)


def report(name: str, summary: dict) -> None:
    """One `estimate` run's line: real-time factor, mean stage costs, estimates; then the spreads."""
    t, stream = summary["timings_ms"], summary["stream"]
    print(
        f"  {name}: {summary['real_time_factor']:.2f}× real time ({summary['frames']} frames at "
        f"{summary['fps']:.1f} fps; pose {t['pose']:.1f} ms, encoding {t['encode']:.1f} ms a frame, decision "
        f"{t['decide']:.2f} ms); {stream['estimates']} estimates in {stream['windows']} windows; "
        f"pipeline: {summary['pipeline']}"
    )
    spreads = {"a frame's whole work": summary["per_frame_ms"], **summary["stage_ms"]}
    print("    ms p50 / p95 / max: " + "; ".join(
        f"{stage} {s['p50']:.1f} / {s['p95']:.1f} / {s['max']:.1f}" for stage, s in spreads.items() if s
    ))  # fmt: skip


def side_by_side(clips: list[Path], out: Path) -> Path:
    """The clips' frames side by side (each resized to 480 px high; as long as the shortest, at the first
    one's frame rate), with the first one's sound: an MPEG-4 video at `out`."""
    captures = [cv2.VideoCapture(str(c)) for c in clips]
    fps = captures[0].get(cv2.CAP_PROP_FPS) or 25.0
    silent, writer = out.with_name("silent-" + out.name), None
    while True:
        images = [capture.read() for capture in captures]
        if not all(ok for ok, _ in images):
            break
        row = np.hstack([cv2.resize(im, (round(im.shape[1] * 480 / im.shape[0]) // 2 * 2, 480)) for _, im in images])
        if writer is None:
            writer = cv2.VideoWriter(str(silent), cv2.VideoWriter_fourcc(*"mp4v"), fps, (row.shape[1], row.shape[0]))
        writer.write(row)
    if writer is None:
        raise SystemExit(f"{clips[0]}: no frame could be read")
    writer.release()
    sound = read_audio(clips[0])
    mux_audio(silent, sound.samples, sound.rate, out)
    return out


def with_speech(run: Path, clips: list[Path], tmp: Path) -> None:
    print("with speech: python -m addressee.estimate on real video with its sound, MediaPipe, who speaks found")
    video = clips[0] if len(clips) == 1 else side_by_side(clips, tmp / "talking.mp4")
    name = " + ".join(c.name for c in clips) + (" side by side" if len(clips) > 1 else "")
    cfg = compose([f"run={run}", f"video={video}", f"out={tmp / 'talking'}", "threads=1", "progress=false",
                   "pose.source=mediapipe"], "estimate")  # fmt: skip
    with contextlib.redirect_stdout(io.StringIO()):
        summary = estimate(cfg)
    report(f"{name}, {summary['frames']} frames at {summary['fps']:.1f} fps", summary)
    speech, frame = summary["speech"], summary["per_frame_ms"]
    held = "held" if frame["p95"] <= 80 and frame["p50"] <= 50 else "NOT held"
    print(f"    {speech['stretches']} stretches of speech, {speech['named']} named ({speech['by_source']}); "
          f"a frame's work ≤ 80 ms at p95 and ≤ 50 ms median: {held}")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--run", type=Path, help="a run folder (default: the paper's intermediate model, random)")
    parser.add_argument("--video", type=Path, help="a video of people for the MediaPipe real-time factor")
    parser.add_argument("--repeats", type=int, default=40)
    parser.add_argument("--seconds", type=float, default=60.0, help="seconds of each video to run")
    parser.add_argument("--talking", type=Path, nargs="+", help="one or two videos of people talking, with sound")
    args = parser.parse_args()
    talking = args.talking or [c for c in TALKING if c.is_file()]
    if len(talking) > 2 or any(not c.is_file() for c in talking):
        parser.error("--talking takes one or two video files that exist")
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads available")
    latency(args.repeats)
    config = SyntheticConfig(scale=0.25, n_slots=4)  # the recording bench_preprocess.py uses (cached)
    raw = cache_dir() / f"raw-{config.key()}"
    if not (raw / f"slot{config.n_slots - 1:02d}" / "utterances.csv").is_file():
        write_raw_corpus(config, raw, quiet=True)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        frame_source = resized(args.video, tmp / "one.mp4", 1.0) if args.video else raw / "slot00" / "naovideo.avi"
        capture = cv2.VideoCapture(str(frame_source))
        ok, image = capture.read()
        if ok:
            mediapipe_latency(image, args.repeats)
        run = args.run or untrained_run(tmp / "run", "intermediate")
        real_time(run, raw / "slot00", args.video, tmp, args.seconds)
        if talking and importlib.util.find_spec("mediapipe") is not None:
            with_speech(run, talking, tmp)
        else:
            print("with speech: skipped (no --talking video, or MediaPipe not installed)")


if __name__ == "__main__":
    main()
