"""SPEC §3 end to end, one slot at a time, into a `StoreWriter` (resumable: finished slots are skipped,
an interrupted slot is redone — it only ever exists under a temporary name until complete).

Per slot: utterances from the annotations → one frame every 80 ms from the video → the people's
poses (OpenPose JSON) → who is who (§3.4) → the speaker's face crop (§3.5) → missing-data exclusion
(§3.6) → sequences (§3.7) → flip (§5). Everything dropped is counted with its reason.
"""

from __future__ import annotations

import json
import re
import time
from collections import Counter
from pathlib import Path

import cv2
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
from addressee.data.frames import crop_face, normalise_keypoints, order_people
from addressee.data.openpose import read_openpose_json
from addressee.data.sequences import append_sequences, sequence_frames
from addressee.data.store import FRAME_COLUMNS, FRAMES_PER_SEQUENCE, SlotData, StoreWriter, atomic_write_bytes
from addressee.data.video import VideoReader
from addressee.errors import AddresseeError
from addressee.labels import ADDRESSEES
from addressee.preprocess.mediapipe_pose import MediaPipePose

DROP_REASONS = ("too short", "missing face", "missing pose", "unknown label", "outside the video")
_FRAME_NUMBER = re.compile(r"(\d+)_keypoints\.json$")
SIDES = {"left": 0, "right": 1}


def read_utterances(slot_dir: Path, cfg: DictConfig) -> tuple[list[Utterance], Counter]:
    """The slot's utterances in time order, from the configured annotation format."""
    mapping = {**DEFAULT_MAPPING, **OmegaConf.to_container(cfg.addressee_map, resolve=True)}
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


def index_openpose(folder: Path) -> dict[int, Path]:
    """OpenPose's `<video>_<frame number>_keypoints.json` files, by frame number."""
    if not folder.is_dir():
        raise AddresseeError(folder, "OpenPose folder is missing")
    index = {}
    for path in folder.iterdir():
        match = _FRAME_NUMBER.search(path.name)
        if match:
            index[int(match.group(1))] = path
    if not index:
        raise AddresseeError(folder, "holds no *_keypoints.json files")
    return index


def process_slot(slot_dir: Path, cfg: DictConfig, progress: tqdm | None = None) -> tuple[SlotData, dict]:
    """One slot → its SlotData (flipped copies added) and a report of what was kept and dropped."""
    name = slot_dir.name
    utterances, drops = read_utterances(slot_dir, cfg)
    dropped_reading = sum(drops.values()) - sum(v for k, v in drops.items() if k.startswith("unknown label '"))
    if not utterances:
        raise AddresseeError(slot_dir, "is an empty slot: its annotations hold no utterance")
    sides = {speaker: SIDES[str(side)] if str(side) in SIDES else int(side) for speaker, side in cfg.speakers.items()}
    if cfg.pose.source not in ("openpose", "mediapipe"):
        raise AddresseeError("pose.source", f"is {cfg.pose.source!r}; expected openpose or mediapipe")
    normalised = bool(cfg.pose.normalised)
    video = VideoReader(slot_dir / cfg.corpus.video)
    estimator, poses_at = None, {}
    if cfg.pose.source == "mediapipe":  # the people are found in the frames themselves: no OpenPose folder
        estimator = MediaPipePose(**OmegaConf.to_container(cfg.pose.mediapipe, resolve=True))
    else:
        poses_at = index_openpose(slot_dir / cfg.pose.dir)
    out: dict[str, list] = {"faces": [], "poses": [], "rows": []}
    sequence_id = 0
    frames_read = 0
    for utterance_id, utterance in enumerate(utterances):
        if utterance.speaker not in sides:
            raise AddresseeError(slot_dir, f"speaker {utterance.speaker!r} is not in `speakers` ({sorted(sides)})")
        side = sides[utterance.speaker]
        times = utterance.frame_times()
        indices = [video.index(t) for t in times]
        if progress is not None:
            progress.update(len(times))
        chunks = sequence_frames(len(times))
        if not chunks:
            drops["too short"] += 1
            continue
        if indices[-1] >= video.frame_count:
            drops["outside the video"] += 1
            continue
        utter_faces, utter_poses, reason = [], [], None
        for k in indices:
            image = None
            if estimator is not None:  # MediaPipe needs the frame first
                image = video.frame(k)
                frames_read += 1
                found = estimator(image)
            elif k in poses_at:
                found = read_openpose_json(poses_at[k], video.width, video.height, normalised)
            else:
                reason = "missing pose"
                break
            people = order_people(found)
            if len(people) < 2:  # who is who needs both people (SPEC §3.4)
                reason = "missing pose"
                break
            if image is None:
                image = video.frame(k)
                frames_read += 1
            face = crop_face(image, people[side])  # crop, then BGR → RGB: the same pixels, 1/100 the work
            if face is None:
                reason = "missing face"
                break
            utter_faces.append(cv2.cvtColor(face, cv2.COLOR_BGR2RGB))
            utter_poses.append(normalise_keypoints(people[side], video.width, video.height))
        if reason is not None:  # SPEC §3.6: the whole utterance goes
            drops[reason] += 1
            continue
        row = (name, f"{name}-{utterance.speaker}", utterance_id, utterance.addressee)
        sequence_id = append_sequences(out, chunks, utter_faces, utter_poses, times, row, sequence_id)
    video.close()
    if estimator is not None:
        estimator.close()
    if not out["rows"]:
        raise AddresseeError(
            slot_dir, f"no sequence is left: all {len(utterances)} utterances were dropped ({dict(drops)})"
        )
    frames = pd.DataFrame(out["rows"], columns=list(FRAME_COLUMNS)).astype(FRAME_COLUMNS)
    slot = SlotData(name, np.concatenate(out["faces"]), np.concatenate(out["poses"]), frames)
    slot = add_flipped(slot, bool(cfg.flip.swap_keypoints))
    counts = slot.frames.iloc[::FRAMES_PER_SEQUENCE]["addressee"].value_counts()
    report = {
        "utterances": len(utterances) + dropped_reading,
        "utterances_kept": int(slot.frames[~slot.frames["flipped"]]["utterance"].nunique()),
        "frames_read": frames_read,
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
    return slot, report


def _process_and_write(slot_dir: str, cfg_container: dict, quiet: bool, position: int) -> tuple[str, dict]:
    """One slot, processed and written atomically (in a worker process when `jobs` > 1)."""
    cfg = OmegaConf.create(cfg_container)
    slot_dir = Path(slot_dir)
    with tqdm(desc=slot_dir.name, unit="frame", disable=quiet, position=position, leave=True) as bar:
        slot, report = process_slot(slot_dir, cfg, bar)
    StoreWriter(cfg.output).write_slot(slot, report)
    return slot_dir.name, report


def preprocess(cfg: DictConfig, quiet: bool = False) -> dict:
    """All slots of `cfg.corpus.root` into the store at `cfg.output`; returns (and saves) the summary.

    Slots already in the store are skipped (a rerun resumes); `jobs` > 1 processes slots in parallel
    processes — video decoding is the bottleneck, and slots are independent."""
    root = Path(cfg.corpus.root)
    if not root.is_dir():
        raise AddresseeError(root, "corpus folder is missing")
    names = list(cfg.corpus.slots) if cfg.corpus.slots else sorted(d.name for d in root.iterdir() if d.is_dir())
    if not names:
        raise AddresseeError(root, "holds no slot folders")
    writer = StoreWriter(cfg.output)
    reports: dict[str, dict] = {}
    start = time.perf_counter()
    todo = []
    for name in names:
        if writer.has_slot(name) and writer.slot_report(name) is not None:
            reports[name] = writer.slot_report(name)
            if not quiet:
                print(f"{name}: already in the store, skipped")
        else:
            todo.append(name)
    container = OmegaConf.to_container(cfg, resolve=True)
    jobs = max(1, int(cfg.get("jobs", 1)))
    if jobs == 1 or len(todo) <= 1:
        for name in todo:
            reports[name] = _process_and_write(str(root / name), container, quiet, 0)[1]
    else:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=jobs) as pool:
            futures = [
                pool.submit(_process_and_write, str(root / n), container, quiet, i % jobs) for i, n in enumerate(todo)
            ]
            for future in futures:
                name, report = future.result()  # re-raises a worker's AddresseeError here
                reports[name] = report
    meta = {"kind": "preprocessed", "source": str(root.resolve()), "config": container}
    writer.finish(names, meta)
    summary = {
        "slots": {name: reports[name] for name in names},
        "total": {
            "utterances": sum(r["utterances"] for r in reports.values()),
            "frames_read": sum(r["frames_read"] for r in reports.values()),
            "frames_decoded": sum(r.get("frames_decoded", 0) for r in reports.values()),
            "pose_frames": sum(r.get("pose_frames", 0) for r in reports.values()),
            "pose_passes": sum(r.get("pose_passes", 0) for r in reports.values()),
            "pose_seconds": round(sum(r.get("pose_seconds", 0.0) for r in reports.values()), 3),
            "seeks": sum(r.get("seeks", 0) for r in reports.values()),
            "sequences": {a: sum(r["sequences"][a] for r in reports.values()) for a in ADDRESSEES},
            "dropped": {d: sum(r["dropped"][d] for r in reports.values()) for d in DROP_REASONS},
        },
        "seconds": round(time.perf_counter() - start, 2),
    }
    atomic_write_bytes(Path(cfg.output) / "preprocess_summary.json", json.dumps(summary, indent=2).encode())
    return summary


def print_summary(summary: dict, output: str) -> None:
    total = summary["total"]
    rate = total["frames_read"] / max(summary["seconds"], 1e-9)
    print(
        f"\nstore {output}: {len(summary['slots'])} slots, {total['utterances']} utterances, "
        f"{total['frames_read']} frames sampled ({total['frames_decoded']} decoded), {summary['seconds']} s "
        f"= {rate:.0f} sampled frames/s"
    )
    if total.get("pose_frames"):  # MediaPipe's own rate: the estimator, not the video or the crops
        seconds = max(total["pose_seconds"], 1e-9)
        print(
            f"  MediaPipe poses: {total['pose_frames']} frames, {total['pose_passes']} passes in {seconds:.1f} s "
            f"= {total['pose_frames'] / seconds:.1f} frames/s, {1000 * seconds / total['pose_passes']:.0f} ms a pass"
        )
    print("  sequences (after flipping): " + ", ".join(f"{a} {n}" for a, n in total["sequences"].items()))
    print("  dropped utterances: " + ", ".join(f"{r} {n}" for r, n in total["dropped"].items()))
    unknown = Counter()
    for report in summary["slots"].values():
        unknown.update(report.get("unknown_labels", {}))
    if unknown:
        print("  unknown labels: " + ", ".join(f"{k} ×{v}" for k, v in unknown.most_common()))
    print(f"  summary saved as {Path(output) / 'preprocess_summary.json'}")
