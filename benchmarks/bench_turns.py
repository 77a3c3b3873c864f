"""Turns that abut, on real faces: speaker time with and without splitting (docs/speakers.md#turns-that-abut).

    python benchmarks/bench_turns.py [A B] [--media DIR] [--finder landmarker|passes] [--out DIR]      (make bench)

Two real talking-head clips with their own sound (by default video-retalking's 2.mp4 and 3.mp4, fetched
by the user into `--media` as for `benchmarks/calibrate_mouth.py`, SHA-256 checked) make one recording of
two people side by side: A on the left talks while B's first frame stands still on
the right, until A's voice last stops; then B talks, from where B's voice first starts, while A's last
frame stands still. The sound is A's, then B's, cut there, so the voice runs from one turn into the
other without a pause. The reference turns are where each clip's own voice activity (Silero, on that clip's
sound alone) found speech, credited to that clip's side: not the mouths this scores.

`python -m addressee.speakers` runs on it with MediaPipe poses and the mouths (no direction: the sound
is mono), once with `speech.split_turns=true` (the default) and once with false, and prints the speaker
time of each against the reference (the share of speech credited to the right person, to the wrong one,
and to nobody) and the stretches found. A listener who stands still is the easy case for the mouths: a
real one nods and smiles.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
from calibrate_mouth import FILES

from addressee.config import compose
from addressee.data.synthetic.audio_files import mux_audio
from addressee.files import first_missing
from addressee.paths import PROJECT_DIR
from addressee.perception.audio.track import RATE, read_audio
from addressee.perception.audio.voice import VoiceConfig, detect_speech
from addressee.speakers import find_speakers

HEIGHT, GAP = 360, 160  # each clip's height in the recording, and the grey gap between the two people


def frames_of(clip: Path) -> tuple[list[np.ndarray], float]:
    capture = cv2.VideoCapture(str(clip))
    fps = capture.get(cv2.CAP_PROP_FPS)
    frames = []
    while True:
        ok, image = capture.read()
        if not ok:
            break
        frames.append(cv2.resize(image, (round(image.shape[1] * HEIGHT / image.shape[0]), HEIGHT)))
    if not frames or not fps:
        sys.exit(f"{clip}: no frame could be read")
    return frames, fps


def composed(a: Path, b: Path, out: Path) -> tuple[Path, list[tuple[str, float, float]]]:
    """The two-person recording at `out` and its reference turns (side, start ms, end ms). A is cut where
    its voice last stops and B starts where its voice first starts, so the turns abut."""
    (fa, fps), (fb, fps_b) = frames_of(a), frames_of(b)
    if abs(fps - fps_b) > 0.01:
        sys.exit(f"{b}: {fps_b:.2f} fps, but {a} has {fps:.2f}: the two clips need one frame rate")
    sounds = [read_audio(clip).mono() for clip in (a, b)]
    speech = [detect_speech(sound, RATE, VoiceConfig()) for sound in sounds]
    for clip, found in zip((a, b), speech, strict=True):
        if not found:
            sys.exit(f"{clip}: no speech found in its sound")
    pad = VoiceConfig().pad_ms  # the detector widens each stretch by this much: the voice itself is inside
    join, b_from = speech[0][-1][1] - pad, speech[1][0][0] + pad  # A's voice stops, B's starts
    frame_ms, width = 1000.0 / fps, fa[0].shape[1] + GAP + fb[0].shape[1]
    total = join + (len(fb) * frame_ms - b_from)
    silent = out.with_name("silent-" + out.name)
    writer = cv2.VideoWriter(str(silent), cv2.VideoWriter_fourcc(*"mp4v"), fps, (width + width % 2, HEIGHT))
    gap = np.full((HEIGHT, GAP + width % 2, 3), 128, np.uint8)
    for k in range(int(total // frame_ms)):
        t = k * frame_ms
        if t < join:  # A talks, B's first voiced frame stands still
            left, right = fa[min(k, len(fa) - 1)], fb[int(b_from // frame_ms)]
        else:  # B talks, A's last voiced frame stands still
            left, right = (
                fa[min(int(join // frame_ms), len(fa) - 1)],
                fb[min(int((t - join + b_from) // frame_ms), len(fb) - 1)],
            )
        writer.write(np.hstack([left, gap, right]))
    writer.release()
    cut = [sounds[0][: round(join * RATE / 1000)], sounds[1][round(b_from * RATE / 1000) :]]
    mux_audio(silent, np.concatenate(cut)[None].astype(np.float32), RATE, out)
    turns = [("left", s, min(e, join)) for s, e in speech[0] if s < join]
    turns += [("right", join + max(s - b_from, 0.0), join + e - b_from) for s, e in speech[1]]
    return out, turns


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("clips", nargs="*", type=Path, help="two talking-head videos with sound (default: 2.mp4 3.mp4)")
    parser.add_argument("--media", type=Path, default=PROJECT_DIR / "outputs" / "media" / "video-retalking")
    parser.add_argument("--finder", default="landmarker", choices=("landmarker", "passes"), help="MediaPipe's finder")
    parser.add_argument("--out", type=Path, help="keep the recording, its reference and the results here")
    args = parser.parse_args(argv)
    if args.clips and len(args.clips) != 2:
        parser.error("give two clips, or none for the default pair")
    if not args.clips:
        missing = first_missing(args.media, {name: FILES[name] for name in ("2.mp4", "3.mp4")})
        if missing is not None:
            print(f"bench_turns.py skipped: {missing} is missing or not the expected file (see calibrate_mouth.py)")
            return
    a, b = args.clips or [args.media / "2.mp4", args.media / "3.mp4"]
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.out or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        video, turns = composed(a, b, folder / "two_turns.mp4")
        labels = folder / "reference.csv"
        names = {"left": "person1", "right": "person2"}  # the speakers config's default names for the two sides
        table = pd.DataFrame([(names[s], round(t0), round(t1), "ROBOT") for s, t0, t1 in turns])
        table.to_csv(labels, header=["speaker", "start_ms", "end_ms", "addressee"], index=False)
        print(f"{video.name}: {a.name} on the left, then {b.name} on the right; reference turns (s): "
              + ", ".join(f"{s} {t0 / 1000:.2f}–{t1 / 1000:.2f}" for s, t0, t1 in turns))  # fmt: skip
        print(f"{'split_turns':<12}{'credited':>9}{'wrong':>7}{'nobody':>8}  stretches found (speaker, s)")
        for split in (True, False):
            cfg = compose(
                [f"video={video}", f"out={folder / f'found-{split}.csv'}", f"labels={labels}", "progress=false",
                 "pose.source=mediapipe", f"pose.mediapipe.finder={args.finder}", f"speech.split_turns={split}"],
                "speakers",
            )  # fmt: skip
            with contextlib.redirect_stdout(io.StringIO()):
                summary = find_speakers(cfg)
            score = summary["scores"]["speaker_time"]
            found = pd.read_csv(folder / f"found-{split}.csv")
            stretches = ", ".join(
                f"{r.speaker} {r.start_ms / 1000:.2f}–{r.end_ms / 1000:.2f}" for r in found.itertuples()
            )
            shares = f"{score['credited']:>9.3f}{score['misattributed']:>7.3f}{score['unnamed']:>8.3f}"
            print(f"{str(split):<12}{shares}  {stretches}")
            (folder / f"summary-{split}.json").write_text(json.dumps(summary, indent=2, default=str))


if __name__ == "__main__":
    main(sys.argv[1:])
