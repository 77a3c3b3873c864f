"""Import the reference implementation's layout into a sequence store, and export a store to it.

    dataset_slots/<slot>/face_s/*.jpg          the speaker's face crops
    dataset_slots/<slot>/pose_s/*.npy          the speaker's poses, float [18, 3], normalised
    dataset_slots/<slot>/<label file>          tab-separated, one row per frame, at least the columns
                                               LABEL ADDRESSEE SEQUENCE SLOT N_INTERVAL FACE_SPEAKER POSE_SPEAKER

Rows of one SEQUENCE are its 10 frames in order; N_INTERVAL is the utterance. SPEAKER and FRAME_MSEC
are used where present, else read from the file names (`..._sp<k>_...msec_<t>.jpg`). Rows whose files
end in `_flipped` are the reference's own flipped copies (its augmented label file): they are kept as
such; a label file without them is flipped here, the project's way (method §5).

`export_reference` writes a store in the same layout, so that the reference's own training code can
read our corpora (benchmarks/bench_vs_reference.py) and `import_reference` gives the store back.
"""

from __future__ import annotations

import re
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
from tqdm import tqdm

from addressee.data.augment import add_flipped
from addressee.data.store import (
    FACE_SHAPE,
    FRAME_COLUMNS,
    FRAMES_PER_SEQUENCE,
    SequenceStore,
    SlotData,
    write_store,
)
from addressee.errors import AddresseeError
from addressee.files import atomic_dir
from addressee.labels import REFERENCE_LABELS, REFERENCE_NAMES

REQUIRED = ("LABEL", "ADDRESSEE", "SEQUENCE", "SLOT", "N_INTERVAL", "FACE_SPEAKER", "POSE_SPEAKER")
DEFAULT_LABEL_FILE = "lstm_label_no_doubles.csv"
#: The reference's name for a label file that holds its flipped copies, as every exported slot does.
EXPORT_LABEL_FILE = "lstm_label_augmented_no_doubles.csv"
_TRAILING_NUMBER = re.compile(r"(\d+)$")
_SPEAKER = re.compile(r"_sp(\d+)_")
_MSEC = re.compile(r"msec_(\d+)")


def _read_labels(path: Path) -> pd.DataFrame:
    if not path.is_file():
        raise AddresseeError(path, "label file is missing")
    try:
        table = pd.read_csv(path, sep="\t", dtype=str, keep_default_na=False)
    except (pd.errors.ParserError, UnicodeDecodeError) as err:
        raise AddresseeError(path, f"is not a readable tab-separated file ({err})") from None
    missing = [c for c in REQUIRED if c not in table.columns]
    if missing:
        raise AddresseeError(path, f"missing column(s) {', '.join(missing)} (is it tab-separated?)")
    unknown = sorted(set(table["ADDRESSEE"]) - set(REFERENCE_NAMES))
    if unknown:
        raise AddresseeError(path, f"unknown addressee(s) {unknown}; expected {sorted(REFERENCE_NAMES)}")
    return table


def _read_face(path: Path) -> np.ndarray:
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise AddresseeError(path, "face image is missing or not a readable image")
    if image.shape[:2] != FACE_SHAPE[:2]:
        image = cv2.resize(image, FACE_SHAPE[1::-1], interpolation=cv2.INTER_LINEAR)
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def _read_pose(path: Path) -> np.ndarray:
    try:
        pose = np.load(path)
    except (OSError, ValueError) as err:
        raise AddresseeError(path, f"pose is missing or not a readable .npy array ({err})") from None
    if pose.size != 54:
        raise AddresseeError(path, f"pose has shape {pose.shape}, expected [18, 3]")
    return pose.reshape(18, 3).astype(np.float32)


def import_slot(slot_dir: Path, label_file: str, swap_keypoints: bool) -> tuple[SlotData, dict]:
    name = slot_dir.name
    labels_path = slot_dir / label_file
    table = _read_labels(labels_path)
    faces, poses, rows = [], [], []
    flipped_in_file = table["FACE_SPEAKER"].str.contains("_flipped").to_numpy()
    utterances = pd.to_numeric(table["N_INTERVAL"], errors="coerce")
    if utterances.isna().any():
        raise AddresseeError(labels_path, "N_INTERVAL holds a value that is not a number")
    # A flipped copy is its own utterance for voting (method §8): give it an id of its own.
    offset = int(utterances.max()) + 1
    utterance_ids = np.where(flipped_in_file, utterances.to_numpy() + offset, utterances.to_numpy()).astype(np.int64)
    position_in_utterance: dict[int, int] = {}
    for sequence_id, (seq, group) in enumerate(table.groupby("SEQUENCE", sort=False)):
        if len(group) != FRAMES_PER_SEQUENCE:
            raise AddresseeError(labels_path, f"sequence {seq} has {len(group)} rows, expected {FRAMES_PER_SEQUENCE}")
        addressees = group["ADDRESSEE"].unique()
        if len(addressees) != 1:
            raise AddresseeError(labels_path, f"sequence {seq} mixes addressees {sorted(addressees)}")
        utterance = int(utterance_ids[group.index[0]])
        position = position_in_utterance.get(utterance, 0)
        position_in_utterance[utterance] = position + 1
        for frame, (i, row) in enumerate(group.iterrows()):
            faces.append(_read_face(slot_dir / "face_s" / row["FACE_SPEAKER"].replace(".npy", ".jpg")))
            poses.append(_read_pose(slot_dir / "pose_s" / row["POSE_SPEAKER"]))
            speaker = row.get("SPEAKER") or (_SPEAKER.search(row["FACE_SPEAKER"]) or (None, "?"))[1]
            time_ms = row.get("FRAME_MSEC") or (_MSEC.search(row["FACE_SPEAKER"]) or (None, "-1"))[1]
            rows.append(
                (
                    name,
                    f"{name}-sp{str(speaker).split('.')[0]}",  # speaker ids repeat across slots in the reference
                    utterance,
                    sequence_id,
                    position,
                    frame,
                    int(float(time_ms)),
                    REFERENCE_NAMES[row["ADDRESSEE"]],
                    bool(flipped_in_file[i]),
                )
            )
    if not rows:
        raise AddresseeError(labels_path, "holds no sequences")
    frames = pd.DataFrame(rows, columns=list(FRAME_COLUMNS)).astype(FRAME_COLUMNS)
    slot = SlotData(name, np.stack(faces), np.stack(poses), frames)
    report = {
        "sequences_in_file": slot.n_sequences,
        "flipped_in_file": int(flipped_in_file.sum()) // FRAMES_PER_SEQUENCE,
    }
    if not flipped_in_file.any():
        slot = add_flipped(slot, swap_keypoints)
    report["sequences"] = slot.n_sequences
    return slot, report


def import_reference(
    source: str | Path,
    dest: str | Path,
    label_file: str = DEFAULT_LABEL_FILE,
    swap_keypoints: bool = True,
    quiet: bool = False,
) -> dict[str, dict]:
    """Convert a reference `dataset_slots/` folder into a store at `dest` (written atomically)."""
    source = Path(source)
    if not source.is_dir():
        raise AddresseeError(source, "is not a directory")
    slot_dirs = sorted(d for d in source.iterdir() if d.is_dir() and (d / label_file).is_file())
    if not slot_dirs:
        raise AddresseeError(source, f"holds no slot folder with a {label_file}")
    reports: dict[str, dict] = {}

    def slots():
        for slot_dir in tqdm(slot_dirs, desc="importing slots", unit="slot", disable=quiet):
            slot, reports[slot_dir.name] = import_slot(slot_dir, label_file, swap_keypoints)
            yield slot

    meta = {
        "kind": "reference",
        "source": str(source.resolve()),
        "label_file": label_file,
        "swap_keypoints": swap_keypoints,
    }
    write_store(dest, slots(), meta)
    return reports


# ----------------------------------------------------------------------------------------------- export


def _speaker_numbers(speakers: pd.Series) -> dict[str, int]:
    """The reference numbers speakers inside a slot: keep a trailing number where every id has a
    distinct one (`slot00-person2` → 2), else number them in order of appearance from 1."""
    names = list(dict.fromkeys(speakers))
    numbers = [m for m in (_TRAILING_NUMBER.search(name) for name in names) if m is not None]
    if len(numbers) == len(names) and len({int(m[1]) for m in numbers}) == len(names):
        return {name: int(m[1]) for name, m in zip(names, numbers, strict=True)}
    return {name: k + 1 for k, name in enumerate(names)}


def export_slot(slot: SlotData, slot_dir: Path, label_file: str, keep: np.ndarray, quality: int) -> int:
    """Write one slot's kept sequences (`keep`: bool per sequence) as the reference's slot folder."""
    to_reference = {ours: theirs for theirs, ours in REFERENCE_NAMES.items()}
    (slot_dir / "face_s").mkdir(parents=True)
    (slot_dir / "pose_s").mkdir()
    frames = slot.frames
    first = frames.iloc[::FRAMES_PER_SEQUENCE]
    speakers = _speaker_numbers(first["speaker"])
    # The importer gives a flipped row the utterance N_INTERVAL + (largest N_INTERVAL + 1); writing a
    # flipped copy's id less that offset makes the round trip give the stored ids back.
    unflipped = first.loc[~first["flipped"].to_numpy(), "utterance"]
    offset = int(unflipped.max()) + 1 if len(unflipped) else 0
    params = [cv2.IMWRITE_JPEG_QUALITY, quality, cv2.IMWRITE_JPEG_SAMPLING_FACTOR, cv2.IMWRITE_JPEG_SAMPLING_FACTOR_444]
    rows = []
    # SEQUENCE runs 0, 1, 2, ... in file order: the reference's join_slot and shuffle_dataset count on it.
    for sequence, block in enumerate(np.flatnonzero(keep)):
        info = first.iloc[block]
        addressee = to_reference[info["addressee"]]
        speaker = speakers[info["speaker"]]
        utterance = int(info["utterance"]) - (offset if info["flipped"] else 0)
        tag = "_flipped" if info["flipped"] else ""
        for frame in range(FRAMES_PER_SEQUENCE):
            i = block * FRAMES_PER_SEQUENCE + frame
            time_ms = int(frames["time_ms"].iat[i])
            # Sequences overlap and pad by repeating frames (method §3.7): one file per row keeps names unique.
            stem = f"{slot.name}_sp{speaker}_add{addressee}_seq{sequence}_{frame}_video_frame_msec_{time_ms}{tag}"
            face, pose = f"face_speaker_{stem}.jpg", f"pose_speaker_{stem}.npy"
            bgr = cv2.cvtColor(np.asarray(slot.faces[i]), cv2.COLOR_RGB2BGR)
            if not cv2.imwrite(str(slot_dir / "face_s" / face), bgr, params):
                raise AddresseeError(slot_dir / "face_s" / face, "could not be written")
            np.save(slot_dir / "pose_s" / pose, np.asarray(slot.poses[i], dtype=np.float32))
            rows.append(
                (REFERENCE_LABELS[addressee], addressee, sequence, slot.name, speaker, utterance, time_ms, face, pose)
            )
    columns = ["LABEL", "ADDRESSEE", "SEQUENCE", "SLOT", "SPEAKER", "N_INTERVAL", "FRAME_MSEC"]
    table = pd.DataFrame(rows, columns=[*columns, "FACE_SPEAKER", "POSE_SPEAKER"])
    table.to_csv(slot_dir / label_file, sep="\t", index_label="index")  # the reference reads index_col='index'
    return len(table) // FRAMES_PER_SEQUENCE


def export_reference(
    store_path: str | Path,
    out_dir: str | Path,
    label_file: str = EXPORT_LABEL_FILE,
    addressees: tuple[str, ...] | None = None,
    quality: int = 100,
    quiet: bool = False,
) -> dict[str, int]:
    """Write the store at `store_path` as the reference's `dataset_slots/` folder `out_dir`: one slot
    folder per slot with face JPEGs, pose .npy files and a tab-separated label file; returns the
    sequences written per slot.

    Flipped copies are written as the reference writes its own (files ending in `_flipped`), so
    `import_reference(out_dir, ..., label_file=label_file)` gives back the store's sequences: poses,
    labels, utterances, positions, times and flags exactly, sequence ids as 0, 1, ... per slot, speaker
    ids as `<slot>-sp<k>`, and faces through JPEG (quality 100, 4:4:4: a few grey levels).
    `addressees` keeps only those sequences (("ROBOT", "LEFT", "RIGHT") for the reference's 3-class
    label file). The folder is built under a temporary name and renamed into place when complete.
    """
    store = SequenceStore(store_path)
    out_dir = Path(out_dir)
    unknown = sorted(set(addressees or ()) - set(REFERENCE_NAMES.values()))
    if unknown:
        raise AddresseeError(out_dir, f"cannot export unknown addressee(s) {unknown}")
    written = {}
    with atomic_dir(out_dir) as tmp:  # nothing half written
        for slot in tqdm(store.slots, desc="exporting slots", unit="slot", disable=quiet):
            stored = slot.frames["addressee"].to_numpy()[::FRAMES_PER_SEQUENCE].astype(str)
            keep = np.isin(stored, list(addressees)) if addressees is not None else np.ones(len(stored), dtype=bool)
            written[slot.name] = export_slot(slot, tmp / slot.name, label_file, keep, quality)
    return written
