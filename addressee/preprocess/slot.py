"""One slot of a recorded corpus → its sequences (method §3): utterances from the annotations → one frame
every 80 ms from the video → the people's poses (OpenPose JSON or MediaPipe) → `speaker_frame`, the
per-frame step every caller shares (who is who, face crop, §3.4–3.5) → missing-data exclusion (§3.6) →
sequences (§3.7) → flip (§5). Everything dropped is counted with its reason.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any, cast

import numpy as np
import pandas as pd
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from addressee.data.annotations import (
    DEFAULT_MAPPING,
    Utterance,
    check_overlaps,
    read_elan,
    read_utterance_csv,
    read_vernissage_xml,
    utterances_from_entries,
)
from addressee.data.augment import add_flipped
from addressee.data.sequences import append_sequences, sequence_frames
from addressee.data.store import FRAME_COLUMNS, FRAMES_PER_SEQUENCE, SlotData
from addressee.errors import AddresseeError
from addressee.labels import ADDRESSEES
from addressee.perception.vision.frame import ALONE, MISSING_FACE, MISSING_POSE, SIDES, SpeakerFrame, speaker_frame
from addressee.perception.vision.mediapipe import MediaPipePose
from addressee.perception.vision.openpose import index_openpose, read_openpose_json
from addressee.perception.vision.video import VideoReader

#: Found speech's lone speaker (docs/speakers.md#one-person-in-view): no place in a two-person corpus.
ONE_IN_VIEW = "one person in view"
DROP_REASONS = ("too short", MISSING_FACE, MISSING_POSE, "unknown label", "outside the video", ONE_IN_VIEW)
POSE_SOURCES = ("openpose", "mediapipe")


def read_utterances(slot_dir: Path, cfg: DictConfig) -> tuple[list[Utterance], Counter]:
    """The slot's utterances in time order, from the configured annotation format."""
    mapping = {**DEFAULT_MAPPING, **cast(dict[str, str], OmegaConf.to_container(cfg.addressee_map, resolve=True))}
    ann = cfg.annotations
    drops: Counter = Counter()
    if ann.format == "vernissage_xml":
        utterances = []
        for speaker, file in ann.vernissage_xml.items():
            times, labels = read_vernissage_xml(slot_dir / file)
            found, dropped = utterances_from_entries(speaker, times, labels, mapping)
            utterances += found
            drops += dropped
        check_overlaps(utterances, slot_dir)
    elif ann.format == "csv":
        utterances, drops = read_utterance_csv(slot_dir / ann.csv, mapping)
    elif ann.format == "elan":
        utterances, drops = read_elan(slot_dir / ann.elan.file, dict(ann.elan.tiers), mapping)
    else:
        raise AddresseeError("annotations.format", f"is {ann.format!r}; expected vernissage_xml, csv or elan")
    return sorted(utterances, key=lambda u: (u.start_ms, u.speaker)), drops


class SlotFrames:
    """A slot's video and pose source: `speaker(k, side)` cuts frame k, decoding the image only when it is
    needed (MediaPipe needs it first; with OpenPose JSON, only once both people were found)."""

    def __init__(self, slot_dir: Path, cfg: DictConfig):
        if cfg.pose.source not in POSE_SOURCES:
            raise AddresseeError("pose.source", f"is {cfg.pose.source!r}; expected openpose or mediapipe")
        self.video = VideoReader(slot_dir / cfg.corpus.video)
        self.estimator, self.poses_at = None, {}
        if cfg.pose.source == "mediapipe":  # the people are found in the frames themselves: no OpenPose folder
            self.estimator = MediaPipePose(
                **cast(dict[str, Any], OmegaConf.to_container(cfg.pose.mediapipe, resolve=True))
            )
        else:
            self.poses_at = index_openpose(slot_dir / cfg.pose.dir)
        self.normalised = bool(cfg.pose.normalised)
        self.frames_read = 0

    def image(self, k: int) -> np.ndarray:
        self.frames_read += 1
        return self.video.frame(k)

    def speaker(self, k: int, side: int) -> SpeakerFrame:
        if self.estimator is not None:
            image = self.image(k)  # the frame's time: what the landmarker finder tracks people by
            return speaker_frame(image, self.estimator(image, 1000.0 * k / self.video.fps), side)
        if k not in self.poses_at:
            return SpeakerFrame(None, None, MISSING_POSE)
        people = read_openpose_json(self.poses_at[k], self.video.width, self.video.height, self.normalised)
        return speaker_frame(lambda: self.image(k), people, side)

    def close(self) -> None:
        self.video.close()
        if self.estimator is not None:
            self.estimator.close()


def speaker_sides(cfg: DictConfig) -> dict[str, int]:
    """`speakers` (speaker → left | right, or 0 | 1) as speaker → side index."""
    return {speaker: SIDES[str(side)] if str(side) in SIDES else int(side) for speaker, side in cfg.speakers.items()}


def cut_utterance(frames: SlotFrames, indices: list[int], side: int) -> tuple[list, list, str | None]:
    """The speaker's faces and poses at the utterance's video frames, or the first frame's drop reason
    (method §3.6: one frame without the speaker's face or pose loses the whole utterance)."""
    faces, poses = [], []
    for k in indices:
        frame = frames.speaker(k, side)
        if frame.reason is not None:
            return [], [], frame.reason
        faces.append(frame.face)
        poses.append(frame.pose)
    return faces, poses, None


def process_slot(slot_dir: Path, cfg: DictConfig, progress: tqdm | None = None) -> tuple[SlotData, dict]:
    """One slot → its SlotData (flipped copies added) and a report of what was kept and dropped."""
    name = slot_dir.name
    utterances, drops = read_utterances(slot_dir, cfg)
    if not utterances:
        raise AddresseeError(slot_dir, "is an empty slot: its annotations hold no utterance")
    sides = speaker_sides(cfg)
    frames = SlotFrames(slot_dir, cfg)
    read = Counter(drops)
    out: dict[str, list] = {"faces": [], "poses": [], "rows": []}
    sequence_id = 0
    for utterance_id, utterance in enumerate(utterances):
        if utterance.speaker == ALONE and ALONE not in sides:
            drops[ONE_IN_VIEW] += 1
            continue
        if utterance.speaker not in sides:
            raise AddresseeError(slot_dir, f"speaker {utterance.speaker!r} is not in `speakers` ({sorted(sides)})")
        times = utterance.frame_times()
        indices = [frames.video.index(t) for t in times]
        if progress is not None:
            progress.update(len(times))
        chunks = sequence_frames(len(times))
        if not chunks:
            drops["too short"] += 1
            continue
        if indices[-1] >= frames.video.frame_count:
            drops["outside the video"] += 1
            continue
        faces, poses, reason = cut_utterance(frames, indices, sides[utterance.speaker])
        if reason is not None:
            drops[reason] += 1
            continue
        row = (name, f"{name}-{utterance.speaker}", utterance_id, utterance.addressee)
        sequence_id = append_sequences(out, chunks, faces, poses, times, row, sequence_id)
    frames.close()
    if not out["rows"]:
        raise AddresseeError(
            slot_dir, f"no sequence is left: all {len(utterances)} utterances were dropped ({dict(drops)})"
        )
    table = pd.DataFrame(out["rows"], columns=list(FRAME_COLUMNS)).astype(FRAME_COLUMNS)
    slot = SlotData(name, np.concatenate(out["faces"]), np.concatenate(out["poses"]), table)
    slot = add_flipped(slot, bool(cfg.flip.swap_keypoints))
    return slot, slot_report(slot, len(utterances), read, drops, frames)


def slot_report(slot: SlotData, n_utterances: int, read: Counter, drops: Counter, frames: SlotFrames) -> dict:
    """What was kept and dropped in a slot, and the work it took (the preprocessing summary's rows).
    `read`: the drops of the annotation reader alone (its unknown labels are listed, not counted)."""
    dropped_reading = sum(v for k, v in read.items() if not k.startswith("unknown label '"))
    counts = slot.frames.iloc[::FRAMES_PER_SEQUENCE]["addressee"].value_counts()
    estimator, video = frames.estimator, frames.video
    return {
        "utterances": n_utterances + dropped_reading,
        "utterances_kept": int(slot.frames[~slot.frames["flipped"]]["utterance"].nunique()),
        "frames_read": frames.frames_read,
        "frames_decoded": video.frames_read + video.frames_grabbed,
        # the pose estimator's share (MediaPipe; 0 when the poses are read from OpenPose JSON)
        "pose_frames": estimator.frames if estimator is not None else 0,
        "pose_passes": estimator.passes if estimator is not None else 0,
        "pose_seconds": round(estimator.seconds, 3) if estimator is not None else 0.0,
        "seeks": video.seeks,
        "sequences": {a: int(counts.get(a, 0)) for a in ADDRESSEES},
        "dropped": {r: int(drops.get(r, 0)) for r in DROP_REASONS},
        "unknown_labels": {
            k.removeprefix("unknown label "): v for k, v in drops.items() if k.startswith("unknown label '")
        },
    }
