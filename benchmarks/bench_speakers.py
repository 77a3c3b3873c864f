"""Who speaks, found live: each stage's cost and the whole pipeline's real-time factor (docs/speakers.md).

    python benchmarks/bench_speakers.py [--run RUN] [--video VIDEO] [--repeats 20]      (make bench)

1. Each stage alone, median ms, with 1 and 2 threads: voice activity (Silero, WebRTC) per second of
   audio; the direction (SRP-PHAT, GCC-PHAT; the NAO's 4 microphones) per 1 s stretch; the mouths
   (Face Mesh, pixels) per person and frame; MediaPipe Pose per 640×480 frame; the paper's network's
   encoding per frame and decision per window. With the budget they add up to at 12.5 sampled frames/s
   and two people.
2. `python -m addressee.estimate` end to end on a synthetic recording with sound and no utterance CSV:
   speech found inline (voice, direction and mouths), with its OpenPose JSON and with MediaPipe poses, 1
   and 2 threads: the real-time factor, the per-stage times, and the latency from speech onset to the
   speaker being named and to the first estimate. `--video`: a real video (its audio and MediaPipe).
Weights do not change the cost: seeded random ones of the paper's network unless `--run`.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import tempfile
from pathlib import Path

import cv2
import torch
from timing import median_ms

from addressee.config import compose
from addressee.data.synthetic import SyntheticConfig
from addressee.data.synthetic.audio_files import mux_audio
from addressee.data.synthetic.raw import write_raw_corpus
from addressee.models import build_model
from addressee.models.loading import untrained_run
from addressee.models.split import split_network
from addressee.perception.audio.direction import DirectionFinder
from addressee.perception.audio.microphones import mic_array
from addressee.perception.audio.track import RATE, read_audio
from addressee.perception.audio.voice import VoiceActivity, VoiceConfig
from addressee.perception.vision.mouth_opening import MouthOpening
from addressee.perception.vision.openpose import index_openpose, read_openpose_json
from addressee.serving.cli import estimate


def _costs(threads: int, audio, image, person, repeats: int) -> dict[str, float]:
    """Each stage's median ms at `threads` torch threads."""
    torch.set_num_threads(threads)
    ten = audio.samples[:, : RATE * 10].mean(axis=0)
    stretch = audio.samples[:, RATE * 2 : RATE * 3]
    out = {}
    silero, webrtc = VoiceConfig(backend="silero", threads=threads), VoiceConfig(backend="webrtc")
    out["voice activity (silero), per s of audio"] = median_ms(lambda: VoiceActivity(silero).push(ten, 0.0), 3) / 10
    out["voice activity (webrtc), per s of audio"] = median_ms(lambda: VoiceActivity(webrtc).push(ten, 0.0), 3) / 10
    srp, gcc = DirectionFinder(mic_array("nao"), RATE, "srp"), DirectionFinder(mic_array("nao"), RATE, "gcc-phat")
    out["direction (srp, nao), per 1 s stretch"] = median_ms(lambda: srp.azimuth(stretch), repeats)
    out["direction (gcc-phat, nao), per 1 s stretch"] = median_ms(lambda: gcc.azimuth(stretch), repeats)
    facemesh, pixels = MouthOpening(backend="facemesh"), MouthOpening(backend="pixels")
    out["mouth (facemesh), per person"] = median_ms(lambda: facemesh(image, person, "left"), repeats)
    out["mouth (pixels), per person"] = median_ms(lambda: pixels(image, person, "left"), repeats)
    try:
        from addressee.perception.vision.mediapipe import MediaPipePose

        pose = MediaPipePose()
        out["MediaPipe Pose, per frame"] = median_ms(lambda: pose(image), repeats)
    except ImportError:
        pass
    torch.manual_seed(0)
    encoder, temporal = split_network(build_model("intermediate", "three_class").eval())
    face = torch.randint(0, 256, (1, 50, 50, 3), dtype=torch.uint8)
    body = torch.rand(1, 18, 3) * 2 - 1
    with torch.inference_mode():
        window = encoder(face, body).expand(10, -1)[None].clone()
        out["encoding (paper's network), per frame"] = median_ms(lambda: encoder(face, body), repeats)
        out["decision (paper's network), per window"] = median_ms(lambda: temporal(window), repeats)
    return out


def stages(slot: Path, repeats: int, video: Path | None) -> None:
    """With `video`, its first frame (real people) for MediaPipe and Face Mesh, posed by MediaPipe."""
    audio = read_audio(slot / "naovideo.avi")
    image = cv2.VideoCapture(str(video or slot / "naovideo.avi")).read()[1]
    people = read_openpose_json(index_openpose(slot / "openpose")[0], image.shape[1], image.shape[0])
    if video is not None:
        from addressee.perception.vision.mediapipe import MediaPipePose

        people = MediaPipePose()(image) or people
    frame = "the --video's first frame" if video is not None else "a synthetic frame"
    print(f"each stage alone, median ms (MediaPipe and the mouths on {frame})")
    print(f"  {'stage':<44}{'1 thread':>10}{'2 threads':>11}")
    one, two = (_costs(t, audio, image, people[0], repeats) for t in (1, 2))
    rows = {k: (one[k], two[k]) for k in one}
    for name, (one, two) in rows.items():
        print(f"  {name:<44}{one:>10.2f}{two:>11.2f}")
    per_second = {}
    for column, threads in ((0, 1), (1, 2)):
        r = {k: v[column] for k, v in rows.items()}
        per_second[threads] = (
            r["voice activity (silero), per s of audio"]
            + r["direction (srp, nao), per 1 s stretch"]
            + 12.5 * (r.get("MediaPipe Pose, per frame", 0.0) + 2 * r["mouth (facemesh), per person"])
            + 12.5 * r["encoding (paper's network), per frame"]
            + 1.25 * r["decision (paper's network), per window"]
        )
    print(
        "  a second of speech, serially (12.5 frames/s, 2 people: Silero, SRP, MediaPipe, Face Mesh, encoding, "
        f"decisions): {per_second[1]:.0f} ms at 1 thread, {per_second[2]:.0f} ms at 2 (budget 1000)"
    )


def end_to_end(run: Path, slot: Path, video: Path | None) -> None:
    print("estimate with speech found inline (no utterance CSV), whole command")
    print(
        f"  {'recording':<11}{'poses':<11}{'threads':>8}{'pipeline':>9}{'× real time':>13}{'voice':>7}{'dir.':>7}"
        f"{'mouth':>7}{'pose':>7}{'enc.':>7}   onset→named  onset→first estimate (median ms)"
    )
    cases = [("synthetic", "openpose", t, p) for t in (1, 2) for p in (False, True)]
    if video is not None:
        cases += [("--video", "mediapipe", t, p) for t in (1, 2) for p in (False, True)]
    for name, poses, threads, pipeline in cases:
        with tempfile.TemporaryDirectory() as tmp:
            if name == "synthetic":
                target, extra = slot / "naovideo.avi", [f"pose.dir={slot / 'openpose'}"]
            else:  # real people, no sidecar: the microphones named
                target, extra = video, ["pose.source=mediapipe", "speech.direction.microphones=nao"]
            cfg = compose(
                [f"run={run}", f"video={target}", f"out={Path(tmp) / 'est'}", "annotate=false", "progress=false",
                 f"threads={threads}", f"pipeline={str(pipeline).lower()}", *extra],
                "estimate",
            )  # fmt: skip
            with contextlib.redirect_stdout(io.StringIO()):
                s = estimate(cfg)
        sp, t = s["speech"], s["speech"]["timings_ms"]
        named = (sp["latency_ms"]["speaker_named"] or {}).get("median", float("nan"))
        first = (sp["latency_ms"]["first_estimate"] or {}).get("median", float("nan"))
        print(
            f"  {name:<11}{poses:<11}{threads:>8}{'yes' if pipeline else 'no':>9}{s['real_time_factor']:>13.2f}"
            f"{t['voice']:>7.2f}{t['direction']:>7.1f}{t['mouth']:>7.1f}{s['timings_ms']['pose']:>7.1f}"
            f"{s['timings_ms']['encode']:>7.1f}   {named:>10.0f}   {first:>20.0f}"
        )
    print(
        "  voice: ms per 96 ms audio block; dir.: per stretch; mouth: per frame (both people); pose, enc.: per frame.\n"
        "  --video: its frames at 12.5 fps, 640×480, looped to 40 s, over the synthetic slot's speech (a load only)"
    )


def with_speech(video: Path, slot: Path, out: Path, seconds: float) -> Path:
    """`video`'s people with the synthetic slot's speech under them: its frames resized to 640×480 and
    sampled at 12.5 fps, looped to `seconds`, the slot's 4-channel sound muxed in. A load for the live
    pipeline on real footage (MediaPipe and Face Mesh find real people): its speech scores mean nothing."""
    capture = cv2.VideoCapture(str(video))
    fps, count = capture.get(cv2.CAP_PROP_FPS), int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
    images = []
    while (frame := capture.read()[1]) is not None:
        images.append(cv2.resize(frame, (640, 480), interpolation=cv2.INTER_AREA))
    capture.release()
    silent = out.with_name("silent.avi")
    writer = cv2.VideoWriter(str(silent), cv2.VideoWriter_fourcc(*"mp4v"), 12.5, (640, 480))  # type: ignore[attr-defined]
    n = int(seconds * 12.5)
    for k in range(n):
        writer.write(images[int(k * 0.08 * fps) % min(count, len(images))])
    writer.release()
    audio = read_audio(slot / "naovideo.wav")
    mux_audio(silent, audio.samples[:, : int(RATE * n * 0.08)], RATE, out)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--run", type=Path, help="a trained run (default: seeded random weights)")
    parser.add_argument("--video", type=Path, help="a real video with sound (MediaPipe poses, its own audio)")
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = write_raw_corpus(SyntheticConfig(seed=0, scale=0.15, n_slots=1), Path(tmp) / "raw", quiet=True)
        slot = root / "slot00"
        run = args.run or untrained_run(Path(tmp) / "run", "intermediate", "three_class", seed=0)
        video = with_speech(args.video, slot, Path(tmp) / "real.avi", 40.0) if args.video else None
        stages(slot, args.repeats, video)
        end_to_end(run, slot, video)
    torch.set_num_threads(2)


if __name__ == "__main__":
    main()
