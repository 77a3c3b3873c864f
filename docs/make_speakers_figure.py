"""Draw docs/speakers_timeline.png: who speaks, found on a synthetic recording with sound, against its
annotation — the voice's speech probability, each cue's answer per stretch, and the two mouths.

python docs/make_speakers_figure.py            (make figure)
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import cast

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from omegaconf import OmegaConf  # noqa: E402

from addressee.config import compose  # noqa: E402
from addressee.data.synthetic import SyntheticConfig  # noqa: E402
from addressee.data.synthetic.raw import write_raw_corpus  # noqa: E402
from addressee.serving.found_speech import find_in_recording, speech_tracker  # noqa: E402
from addressee.serving.recording import FrameSource, OpenPoseFolder, read_turns  # noqa: E402
from addressee.serving.replay import open_audio  # noqa: E402

COLOURS = {"left": "#1f77b4", "right": "#ff7f0e"}
OUT = Path(__file__).with_name("speakers_timeline.png")


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        slot = write_raw_corpus(SyntheticConfig(seed=0, scale=0.15, n_slots=1), Path(tmp) / "raw", quiet=True)
        slot = slot / "slot00"
        cfg = compose([f"video={slot / 'naovideo.avi'}", f"out={Path(tmp) / 'u.csv'}", "pose.dir=x"], "speakers")
        settings = cast(dict, OmegaConf.to_container(cfg.speech, resolve=True))
        video = FrameSource(str(slot / "naovideo.avi"))
        audio = open_audio(settings, str(slot / "naovideo.avi"))
        tracker = speech_tracker(settings, str(slot / "naovideo.avi"), video.width, audio)
        poses = OpenPoseFolder(slot / "openpose", video.width, video.height)
        find_in_recording(video, tracker, audio, lambda k, image: poses(k), progress=False)
        video.close()
        labels, _ = read_turns(slot / "utterances.csv", {"person1": "left", "person2": "right"})
    fig, axes = plt.subplots(3, 1, figsize=(12, 6.2), sharex=True, height_ratios=[1, 1.4, 1])
    times, probs = tracker.voice.probabilities
    ax = axes[0]
    ax.plot(times / 1000, probs, lw=0.7, color="0.25")
    for y, name in ((settings["voice"]["onset"], "onset"), (settings["voice"]["offset"], "offset")):
        ax.axhline(y, ls="--", lw=0.7, color="0.5")
        ax.text(0.2, y + 0.02, name, fontsize=7, color="0.4")
    ax.set_ylabel("speech\nprobability")
    ax.set_title("Who speaks, found on a synthetic recording (4 microphones, drawn faces): a test bed", fontsize=10)
    ax = axes[1]
    rows = ["annotated", "sound", "sight", "both"]
    for t in labels:
        ax.barh(3, (t.end_ms - t.start_ms) / 1000, left=t.start_ms / 1000, color=COLOURS[t.speaker], height=0.6)
    for u in tracker.found:
        answers = {"sound": u.sound, "sight": u.sight, "both": (u.speaker, u.confidence)}
        for row, (side, confidence) in answers.items():
            if side is None:
                continue
            y = 3 - rows.index(row)
            width = (u.end_ms - u.start_ms) / 1000
            alpha = 0.35 + 0.65 * max(0.0, min(1.0, confidence))
            ax.barh(y, width, left=u.start_ms / 1000, color=COLOURS[side], height=0.6, alpha=alpha)
    ax.set_yticks([3, 2, 1, 0], rows)
    ax.set_ylabel("who, per stretch\n(shade: confidence)")
    handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in COLOURS.values()]
    ax.legend(handles, ["left speaker", "right speaker"], loc="upper right", fontsize=7, ncol=2)
    ax = axes[2]
    for side, colour in COLOURS.items():
        t, openings = tracker.motion.history(side)
        gaps = np.flatnonzero(np.diff(t) > 120) + 1  # measured only while speech may be going on
        t, openings = np.insert(t, gaps, np.nan), np.insert(openings, gaps, np.nan)
        ax.plot(t / 1000, openings, lw=0.8, color=colour, label=f"{side} mouth")
    ax.set_ylabel("mouth opening\n(pixels measure)")
    ax.set_title("the mouths are measured only while speech may be going on", fontsize=8, loc="left")
    ax.set_xlabel("time (s)")
    ax.legend(loc="upper right", fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(OUT, dpi=110)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
