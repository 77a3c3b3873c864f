"""Import the reference implementation's layout into a sequence store.

    dataset_slots/<slot>/face_s/*.jpg          the speaker's face crops
    dataset_slots/<slot>/pose_s/*.npy          the speaker's poses, float [18, 3], normalised
    dataset_slots/<slot>/<label file>          tab-separated, one row per frame, at least the columns
                                               LABEL ADDRESSEE SEQUENCE SLOT N_INTERVAL FACE_SPEAKER POSE_SPEAKER

Rows of one SEQUENCE are its 10 frames in order; N_INTERVAL is the utterance. SPEAKER and FRAME_MSEC
are used where present, else read from the file names (`..._sp<k>_...msec_<t>.jpg`). Rows whose files
end in `_flipped` are the reference's own flipped copies (its augmented label file): they are kept as
such; a label file without them is flipped here, the project's way (SPEC §5).
"""

from __future__ import annotations

import re
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
from tqdm import tqdm

from addressee.data.augment import add_flipped
from addressee.data.store import FACE_SHAPE, FRAME_COLUMNS, FRAMES_PER_SEQUENCE, SlotData, write_store
from addressee.errors import AddresseeError
from addressee.labels import REFERENCE_NAMES

REQUIRED = ("LABEL", "ADDRESSEE", "SEQUENCE", "SLOT", "N_INTERVAL", "FACE_SPEAKER", "POSE_SPEAKER")
DEFAULT_LABEL_FILE = "lstm_label_no_doubles.csv"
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
    # A flipped copy is its own utterance for voting (SPEC §8): give it an id of its own.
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
            speaker = row.get("SPEAKER") or (_SPEAKER.search(row["FACE_SPEAKER"]) or [None, "?"])[1]
            time_ms = row.get("FRAME_MSEC") or (_MSEC.search(row["FACE_SPEAKER"]) or [None, "-1"])[1]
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
