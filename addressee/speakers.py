"""`python -m addressee.speakers video=VIDEO out=utterances.csv [labels=CSV] [...]`: who speaks when, found in
a recording from its sound (voice activity, the direction it comes from) and the people's mouths, written
as the utterance CSV that preprocessing and `python -m addressee.estimate` read (docs/speakers.md)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import cast

import hydra
import torch
from omegaconf import DictConfig, OmegaConf

from addressee.config import one_line_errors  # also registers the ${outputs_dir:} resolver
from addressee.errors import AddresseeError, exit_on_error
from addressee.files import atomic_write_bytes
from addressee.paths import CONF_DIR
from addressee.schemas import check
from addressee.serving.cli import turns_from
from addressee.serving.found_speech import find_in_recording, found_lines, speech_summary, speech_tracker, write_found
from addressee.serving.recording import FrameSource, OpenPoseFolder
from addressee.serving.replay import open_audio


def find_speakers(cfg: DictConfig) -> dict:
    """The whole command: returns the summary (also written beside the CSV, as <out>.json)."""
    check("speakers", cfg)
    out = Path(cfg.out)
    if out.suffix.lower() != ".csv":
        raise AddresseeError(out, "is not a .csv file name: out= names the utterance CSV to write")
    if out.is_dir():
        raise AddresseeError(out, "is a folder: out= names the utterance CSV to write")
    if cfg.threads is not None:
        torch.set_num_threads(cfg.threads)
    settings = cast(dict, OmegaConf.to_container(cfg.speech, resolve=True))
    video = FrameSource(str(cfg.video), cfg.max_seconds)
    try:
        labels = turns_from(cfg, video.duration_ms, cfg.labels)[0] if cfg.labels is not None else None
        audio = open_audio(settings, str(cfg.video))
        tracker = speech_tracker(settings, str(cfg.video), video.width, audio)
        poses = _poses(cfg, video)
        played = find_in_recording(video, tracker, audio, poses, bool(cfg.progress))
    finally:
        video.close()
    summary = {
        "video": str(cfg.video),
        **played,
        "threads": torch.get_num_threads(),
        **speech_summary(tracker, labels),
        "faults": tracker.faults,  # the sound's: late, gaps, none at all (each also logged when found)
    }
    out.parent.mkdir(parents=True, exist_ok=True)  # out= may name a folder not made yet
    summary["unnamed_stretches"] = write_found(tracker.found, out, labels)
    atomic_write_bytes(out.with_suffix(".json"), (json.dumps(summary, indent=2, allow_nan=True) + "\n").encode())
    print_summary(summary, out)
    return summary


def _poses(cfg: DictConfig, video: FrameSource):
    """Frame number and image → the people in it: OpenPose JSON, or MediaPipe Pose run on the image."""
    if cfg.pose.source == "openpose":
        folder = OpenPoseFolder(cfg.pose.dir, video.width, video.height, bool(cfg.pose.normalised))
        return lambda k, image: folder(k)
    from addressee.perception.vision.mediapipe import MediaPipePose

    mediapipe = MediaPipePose(**cast(dict, OmegaConf.to_container(cfg.pose.mediapipe, resolve=True)))
    return lambda k, image: mediapipe(image)


def print_summary(summary: dict, out: Path) -> None:
    print(
        f"{summary['frames']} frames ({summary['video_seconds']:.1f} s) in {summary['seconds']:.1f} s: "
        f"{summary['real_time_factor']}× real time, {summary['threads']} thread(s); cues: {summary['cues'] or 'none'}"
    )
    t = summary["timings_ms"]
    print(
        f"  per audio block: voice {t['voice']:.2f} ms; per stretch: direction {t['direction']:.1f} ms; "
        f"per frame: mouths {t['mouth']:.1f} ms, poses {summary['pose_ms'] or float('nan'):.1f} ms "
        f"({summary['posed_frames']} of {summary['frames']} frames)"
    )
    named = summary["named"]
    print(
        f"  {summary['stretches']} stretches of speech, {named} with a speaker "
        f"({', '.join(f'{k} {v}' for k, v in summary['by_source'].items()) or 'none'})"
    )
    scores = summary["scores"]
    if scores:
        print(
            f"  against the annotation ({scores['annotated_utterances']} utterances): detection error "
            f"{scores['detection_error_rate']:.3f} (false alarm {scores['false_alarm_rate']:.3f}, "
            f"missed {scores['miss_rate']:.3f}); matched {scores['matched']:.3f}; onset |error| median "
            f"{scores['onset_median_abs_ms']:.0f} ms, offset {scores['offset_median_abs_ms']:.0f} ms"
        )
        for cue, a in scores["attribution"].items():
            print(f"  who speaks, {cue}: accuracy {a['accuracy']:.3f} over {a['named']} (coverage {a['coverage']:.3f})")
    for line in found_lines(summary):
        print(line)
    print(f"  wrote {out} and {out.with_suffix('.json')}")


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="speakers")
@exit_on_error
def main(cfg: DictConfig) -> None:
    find_speakers(cfg)


if __name__ == "__main__":
    one_line_errors("speakers")
    main()
