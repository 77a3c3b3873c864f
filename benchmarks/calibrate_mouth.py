"""Fit the Face Mesh mouth cue's threshold on real talking-head clips (docs/speakers.md#the-mouth-cue-on-real-faces).

    python benchmarks/calibrate_mouth.py [CLIP ...] [--media DIR] [--vad silero|webrtc] [--out DIR]

Each clip must show one person who is the only voice on the clip's own sound track. The label is the
voice detector's speech on that sound (not the cue): every 80 ms frame ends an 800 ms window, *speaking*
where voice covers ≥ 75 % of it, *silent* where it covers ≤ 25 %, the rest left out and counted
(addressee/evaluation/mouth_calibration.py). The cue is what `estimate` and `python -m addressee.speakers`
compute: MediaPipe's pose, then Face Mesh's lip gap over the face's height on the region the pose gives,
and its speaking score (the openings' standard deviation) over the window.

Without CLIP arguments the clips are the five talking heads of video-retalking's `examples/face/`
(real people, 5–6.6 s each, with their own sound; the repository is Apache-2.0, the footage is not this
project's and is not shipped with it). Put them in `--media` (default outputs/media/video-retalking/)
as 1.mp4 … 5.mp4: the script checks their SHA-256 and, when one is missing or differs, says where to
get it in one line and exits 0 without a figure.

Printed: per clip and over all, the windows of each label, the mouths found and the ROC AUC; the
operating point (the threshold with the largest Youden J) with its true- and false-positive rates, and
the rates at the threshold in use (`mouth_motion.SPEAKING_THRESHOLD["facemesh"]`); the still-mouth level
(under it, the only person in view is not the speaker: someone out of view is), fitted as the 1st
percentile of the speaking windows' scores, and the share of each label under it and under the level in
use (`mouth_motion.STILL_SCORE["facemesh"]`).
Written to `--out` (default outputs/bench/mouth_calibration/): windows.csv (every window's score,
voice share and label) and roc.png.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from addressee.errors import AddresseeError
from addressee.evaluation.mouth_calibration import (
    labels_of,
    operating_point,
    rates_at,
    roc_auc,
    speech_share,
    window_scores,
)
from addressee.files import atomic_write_bytes, first_missing
from addressee.paths import PROJECT_DIR
from addressee.perception.audio.track import RATE, read_audio
from addressee.perception.audio.voice import VoiceConfig, detect_speech
from addressee.perception.vision.mediapipe import MediaPipePose
from addressee.perception.vision.mouth_motion import SPEAKING_THRESHOLD, STILL_SCORE
from addressee.perception.vision.mouth_opening import MouthOpening
from addressee.perception.vision.video import VideoReader

SOURCE = "https://github.com/OpenTalker/video-retalking/raw/d32e8e58248255e2d243eeaf3cba545dbe505ca8/examples/face/"
FILES = {  # name → SHA-256
    "1.mp4": "60fb69b90af2edbcec762530bfab8be5be2753bca9f3f897005772b544313f94",
    "2.mp4": "f7d30499bc380f4d18c18b1837fc1f6eb280fa21d79a9f7c6dd66db94296c43c",
    "3.mp4": "707d58aa3511138bd69e51944a732e010cc6d9063d3d79c178b50fc33cdc0ecf",
    "4.mp4": "414be3ad61f09432adfbc4933e0163539e94f74fc445c2b9114f8c64e38a480e",
    "5.mp4": "f664ca850492bbe151898174f83e054ca90f7390696232a9935e10f88a31dfd4",
}
FRAME_MS, WINDOW_MS = 80.0, 800.0  # the live loop's frame step, the cue's window
STILL_PERCENTILE = 1  # the still-mouth level: a real speaker's window under it this % of the time


def openings(path: Path) -> tuple[np.ndarray, np.ndarray, int]:
    """Frame times (ms, every 80 ms) and the one person's mouth opening at each (NaN: no pose or no mouth);
    the number of frames with more than one person found."""
    video = VideoReader(path)
    poses, mouth = MediaPipePose(max_people=2, finder="landmarker"), MouthOpening(backend="facemesh")
    times, values, crowded = [], [], 0
    try:
        for time_ms in np.arange(0.0, video.duration_ms, FRAME_MS):
            image = video.frame(min(video.index(time_ms), video.frame_count - 1))
            people = poses(image, float(time_ms))
            crowded += len(people) > 1
            opening = mouth(image, people[0], "alone") if len(people) == 1 else None
            times.append(time_ms)
            values.append(np.nan if opening is None else opening)
    finally:
        poses.close()
        video.close()
    return np.array(times), np.array(values, dtype=np.float64), crowded


def clip_windows(path: Path, vad: str) -> dict:
    audio = read_audio(path)
    speech = [
        (a + audio.start_ms, b + audio.start_ms) for a, b in detect_speech(audio.mono(), RATE, VoiceConfig(backend=vad))
    ]
    times, values, crowded = openings(path)
    full = times >= WINDOW_MS - FRAME_MS  # windows that lie inside the clip
    scores, shares = window_scores(times, values, WINDOW_MS)[full], speech_share(times, speech, WINDOW_MS)[full]
    voiced = sum(b - a for a, b in speech) / audio.duration_ms
    return {"times": times[full], "scores": scores, "shares": shares, "labels": labels_of(shares),
            "found": float(np.isfinite(values).mean()), "crowded": crowded, "voiced": voiced}  # fmt: skip


def summary_line(name: str, scores: np.ndarray, labels: np.ndarray, extra: str = "") -> str:
    scored = np.isfinite(scores)
    n = {k: int(((labels == k) & scored).sum()) for k in (1, 0, -1)}
    auc = roc_auc(scores[scored], labels[scored])
    return f"{name:<10} {n[1]:>8} {n[0]:>6} {n[-1]:>8} {int((~scored).sum()):>9} {auc:>6.3f}  {extra}"


def plot(scores: np.ndarray, labels: np.ndarray, point, current, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    thresholds = np.unique(scores)[::-1]
    curve = [rates_at(scores, labels, t) for t in thresholds]
    fig, ax = plt.subplots(figsize=(4.5, 4.5))
    ax.plot([0] + [r.false_positive for r in curve], [0] + [r.true_positive for r in curve], color="k", lw=1.2)
    ax.plot([0, 1], [0, 1], color="0.7", lw=0.8, ls="--")
    ax.scatter([point.false_positive], [point.true_positive], color="C3", zorder=3,
               label=f"fitted {point.threshold:.4f}")  # fmt: skip
    ax.scatter([current.false_positive], [current.true_positive], color="C0", marker="s", zorder=3,
               label=f"in use {current.threshold:.4f}")  # fmt: skip
    ax.set(xlabel="false-positive rate (silent windows)", ylabel="true-positive rate (speaking windows)",
           title=f"mouth cue, ROC AUC {roc_auc(scores, labels):.3f}")  # fmt: skip
    ax.legend(loc="lower right")
    fig.tight_layout()
    tmp = out.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    tmp.replace(out)


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("clips", nargs="*", type=Path, help="talking-head videos with their own sound")
    parser.add_argument("--media", type=Path, default=PROJECT_DIR / "outputs" / "media" / "video-retalking")
    parser.add_argument("--vad", choices=("silero", "webrtc"), default="silero")
    parser.add_argument("--out", type=Path, default=PROJECT_DIR / "outputs" / "bench" / "mouth_calibration")
    args = parser.parse_args(argv)
    clips = args.clips
    if not clips:
        missing = first_missing(args.media, FILES)
        if missing is not None:
            print(f"calibrate_mouth.py skipped: {missing} is missing or not the expected file "
                  f"(get {SOURCE}{missing.name})")  # fmt: skip
            return 0
        clips = [args.media / name for name in FILES]
    start, rows, results = time.perf_counter(), [], {}
    print(f"{'clip':<10} {'speaking':>8} {'silent':>6} {'left out':>8} {'no score':>9} {'AUC':>6}  mouths found, voice")
    for path in clips:
        try:
            r = results[path.name] = clip_windows(path, args.vad)
        except AddresseeError as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
        extra = f"{r['found']:.0%} of frames, {r['voiced']:.0%} of the sound" + (
            f"; {r['crowded']} frames with 2 people (not scored)" if r["crowded"] else ""
        )
        print(summary_line(path.name, r["scores"], r["labels"], extra))
        rows += [
            f"{path.name},{t:.0f},{s:.6f},{v:.3f},{k}"
            for t, s, v, k in zip(r["times"], r["scores"], r["shares"], r["labels"], strict=True)
        ]
    scores = np.concatenate([r["scores"] for r in results.values()])
    labels = np.concatenate([r["labels"] for r in results.values()])
    print(summary_line("all", scores, labels))
    keep = np.isfinite(scores) & (labels >= 0)
    scores, labels = scores[keep], labels[keep]
    if not (labels == 1).any() or not (labels == 0).any():
        print("error: the clips need both speaking and silent windows to fit a threshold", file=sys.stderr)
        return 2
    point, in_use = operating_point(scores, labels), SPEAKING_THRESHOLD["facemesh"]
    current = rates_at(scores, labels, in_use)
    print(f"operating point (largest Youden J): threshold {point.threshold:.4f}, "
          f"true positives {point.true_positive:.3f}, false positives {point.false_positive:.3f}")  # fmt: skip
    print(f"threshold in use {in_use:.4f}: true positives {current.true_positive:.3f}, "
          f"false positives {current.false_positive:.3f}")  # fmt: skip
    still, still_in_use = float(np.percentile(scores[labels == 1], STILL_PERCENTILE)), STILL_SCORE["facemesh"]
    for name, level in (
        (f"fitted ({STILL_PERCENTILE}st percentile of speaking windows)", still),
        ("in use", still_in_use),
    ):
        r = rates_at(scores, labels, level)
        print(f"still-mouth level {name} {level:.4f}: speaking windows under it {1 - r.true_positive:.3f} "
              f"(a lone speaker taken for someone out of view), silent ones {1 - r.false_positive:.3f}")  # fmt: skip
    args.out.mkdir(parents=True, exist_ok=True)
    csv = "clip,time_ms,score,voice_share,label\n" + "\n".join(rows) + "\n"
    atomic_write_bytes(args.out / "windows.csv", csv.encode())
    plot(scores, labels, point, current, args.out / "roc.png")
    print(f"{len(clips)} clips in {time.perf_counter() - start:.0f} s; windows.csv and roc.png in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
