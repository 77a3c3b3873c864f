"""The sequence store: the one on-disk format every corpus reader writes and the datamodule reads.

Layout (docs/store.md)::

    <store>/store.json                 format tag, slot list (fold k holds out slots[k]), metadata
    <store>/slots/<name>/faces.npy     uint8   [F, 50, 50, 3]  the speaker's face crop, RGB
    <store>/slots/<name>/poses.npy     float32 [F, 18, 3]      the speaker's COCO-18 pose (x, y, conf)
    <store>/slots/<name>/frames.parquet  one row per frame, FRAME_COLUMNS

F = 10 × sequences: frames are stored sequence by sequence (rows 10·i … 10·i+9 are sequence i, in
order), so a sequence is a contiguous block and overlapping or padded sequences (method §3.7) simply
repeat their frames. Arrays are memory-mapped on reading; every write goes to a temporary path that
is renamed into place, so a store is either complete or absent.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from addressee.errors import AddresseeError, writing
from addressee.files import atomic_dir, atomic_write_bytes
from addressee.labels import ADDRESSEES
from addressee.perception.vision.face import FACE_SIZE
from addressee.perception.vision.keypoints import N_KEYPOINTS

FORMAT = "addressee-store/1"
FRAMES_PER_SEQUENCE = 10
FACE_SHAPE = (FACE_SIZE, FACE_SIZE, 3)
POSE_SHAPE = (N_KEYPOINTS, 3)
#: Per-frame table: column → dtype. `position` = index of the sequence in its utterance (method §10),
#: `frame` = index of the frame in its sequence, `time_ms` = the frame's time in the recording.
FRAME_COLUMNS: dict[str, str] = {
    "slot": "string",
    "speaker": "string",
    "utterance": "int32",
    "sequence": "int32",
    "position": "int16",
    "frame": "int8",
    "time_ms": "int64",
    "addressee": "string",
    "flipped": "bool",
}
#: Columns that are constant over the 10 frames of a sequence.
SEQUENCE_COLUMNS = ("slot", "speaker", "utterance", "sequence", "position", "addressee", "flipped")
_FILES = ("faces.npy", "poses.npy", "frames.parquet")


@dataclass
class SlotData:
    """One slot (interaction) in memory, ready to write or just read."""

    name: str
    faces: np.ndarray  # uint8 [F, 50, 50, 3]
    poses: np.ndarray  # float32 [F, 18, 3]
    frames: pd.DataFrame  # F rows, FRAME_COLUMNS

    @property
    def n_sequences(self) -> int:
        return len(self.frames) // FRAMES_PER_SEQUENCE


# ----------------------------------------------------------------------------------------------- checks


def _check_array(where: Path, array: np.ndarray, shape: tuple[int, ...], dtype: np.dtype) -> None:
    if array.dtype != dtype:
        raise AddresseeError(where, f"dtype is {array.dtype}, expected {np.dtype(dtype)}")
    if array.ndim != 1 + len(shape) or tuple(array.shape[1:]) != shape:
        raise AddresseeError(where, f"shape is {tuple(array.shape)}, expected [frames, {', '.join(map(str, shape))}]")


def check_poses(where: Path, poses: np.ndarray) -> None:
    """method §3.3 value ranges: |x|, |y| ≤ 1, confidence in [0, 1], no NaN."""
    _check_array(where, poses, POSE_SHAPE, np.dtype(np.float32))
    bad = ~np.isfinite(poses)
    if bad.any():
        frame = int(np.argwhere(bad)[0][0])
        raise AddresseeError(where, f"pose of frame {frame} holds NaN or infinite values")
    xy, conf = poses[..., :2], poses[..., 2]
    if (np.abs(xy) > 1.0 + 1e-6).any():
        frame = int(np.argwhere(np.abs(xy) > 1.0 + 1e-6)[0][0])
        raise AddresseeError(where, f"pose of frame {frame} has |x| or |y| > 1 (coordinates must be normalised)")
    if ((conf < 0) | (conf > 1)).any():
        frame = int(np.argwhere((conf < 0) | (conf > 1))[0][0])
        raise AddresseeError(where, f"pose of frame {frame} has a confidence outside [0, 1]")


def check_frames(where: Path, frames: pd.DataFrame, n_frames: int, slot_name: str) -> pd.DataFrame:
    """Columns, dtypes, label names, and the sequence-block structure; returns the table typed."""
    missing = [c for c in FRAME_COLUMNS if c not in frames.columns]
    if missing:
        raise AddresseeError(where, f"missing column(s) {', '.join(missing)}")
    if len(frames) != n_frames:
        raise AddresseeError(where, f"has {len(frames)} rows but the arrays hold {n_frames} frames")
    if n_frames % FRAMES_PER_SEQUENCE:
        raise AddresseeError(where, f"{n_frames} frames is not a whole number of {FRAMES_PER_SEQUENCE}-frame sequences")
    try:
        frames = frames[list(FRAME_COLUMNS)].astype(FRAME_COLUMNS)
    except (ValueError, TypeError) as err:
        raise AddresseeError(where, f"a column has the wrong type ({err})") from None
    unknown = sorted(set(frames["addressee"].unique()) - set(ADDRESSEES))
    if unknown:
        raise AddresseeError(where, f"unknown addressee label(s) {unknown}; expected {list(ADDRESSEES)}")
    if (frames["slot"] != slot_name).any():
        raise AddresseeError(where, f"rows name a slot other than {slot_name!r}")
    frame_index = frames["frame"].to_numpy().reshape(-1, FRAMES_PER_SEQUENCE)
    if (frame_index != np.arange(FRAMES_PER_SEQUENCE)).any():
        raise AddresseeError(where, "frames are not stored as consecutive 10-frame sequences (column 'frame')")
    for column in SEQUENCE_COLUMNS:
        block = frames[column].to_numpy().reshape(-1, FRAMES_PER_SEQUENCE)
        if (block != block[:, :1]).any():
            raise AddresseeError(where, f"column {column!r} changes inside a sequence")
    sequence_ids = frames["sequence"].to_numpy()[::FRAMES_PER_SEQUENCE]
    if len(np.unique(sequence_ids)) != len(sequence_ids):
        raise AddresseeError(where, "a sequence id is used by more than one sequence")
    return frames.reset_index(drop=True)


def check_slot(slot: SlotData, where: Path) -> SlotData:
    _check_array(where / "faces.npy", slot.faces, FACE_SHAPE, np.dtype(np.uint8))
    check_poses(where / "poses.npy", slot.poses)
    if len(slot.faces) != len(slot.poses):
        raise AddresseeError(where, f"faces.npy has {len(slot.faces)} frames but poses.npy has {len(slot.poses)}")
    frames = check_frames(where / "frames.parquet", slot.frames, len(slot.faces), slot.name)
    return SlotData(slot.name, slot.faces, slot.poses, frames)


def _open_npy(path: Path) -> np.ndarray:
    """Memory-map a .npy file, turning a missing, truncated or foreign file into a one-line error."""
    if not path.is_file():
        raise AddresseeError(path, "file is missing")
    try:
        with open(path, "rb") as f:
            version = np.lib.format.read_magic(f)
            read_header = (
                np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
            )
            shape, _fortran, dtype = read_header(f)
            header_end = f.tell()
    except (ValueError, OSError) as err:
        raise AddresseeError(path, f"not a readable .npy array ({err})") from None
    expected = header_end + int(np.prod(shape)) * dtype.itemsize
    size = path.stat().st_size
    if size < expected:
        raise AddresseeError(path, f"truncated: {size} bytes on disk, its header promises {expected}")
    return np.load(path, mmap_mode="r")


# ----------------------------------------------------------------------------------------------- writing


#: What a store folder may hold besides its slots (and hidden temporary entries of an interrupted write).
STORE_ENTRIES = ("store.json", "slots", "preprocess_summary.json")
SLOT_FILES = (*_FILES, "report.json")


def check_store_output(root: str | Path) -> None:
    """Refuse to write a store into a folder that is neither empty nor a (possibly unfinished) store:
    writing would replace or delete files it did not write. Nothing is changed when it refuses."""
    root = Path(root)
    if not root.exists():
        return
    if not root.is_dir():
        raise AddresseeError(root, "is a file; a store is written into a folder")

    def foreign(folder: Path, allowed: tuple[str, ...]) -> list[Path]:
        return [p for p in sorted(folder.iterdir()) if p.name not in allowed and not p.name.startswith(".")]

    found = foreign(root, STORE_ENTRIES)
    slots = root / "slots"
    if not found and slots.is_dir():
        for slot in sorted(p for p in slots.iterdir() if not p.name.startswith(".")):
            found += [slot] if not slot.is_dir() else foreign(slot, SLOT_FILES)
    elif not found and slots.exists():
        found = [slots]
    if found:
        raise AddresseeError(
            found[0],
            "is not part of a sequence store, so the folder is neither empty nor a store; "
            "write into an empty folder or an earlier store (nothing was changed)",
        )


class StoreWriter:
    """Writes a store slot by slot; each slot lands atomically, `store.json` last.

    A rerun can ask `has_slot` and skip finished slots (resumable preprocessing); a slot that
    was interrupted never appears, because it only exists under a temporary name until complete.
    """

    def __init__(self, root: str | Path):
        self.root = Path(root)
        (self.root / "slots").mkdir(parents=True, exist_ok=True)

    def has_slot(self, name: str) -> bool:
        return all((self.root / "slots" / name / f).is_file() for f in _FILES)

    def write_slot(self, slot: SlotData, report: dict | None = None) -> None:
        """Write one slot atomically; `report` (how it was made) lands beside it as report.json."""
        final = self.root / "slots" / slot.name
        slot = check_slot(slot, final)  # a writer bug must not produce a store the reader rejects
        with atomic_dir(final) as tmp, writing(final):  # a full disk or an interrupt leaves no half-written slot
            np.save(tmp / "faces.npy", np.ascontiguousarray(slot.faces))
            np.save(tmp / "poses.npy", np.ascontiguousarray(slot.poses))
            slot.frames.to_parquet(tmp / "frames.parquet", index=False)
            if report is not None:
                (tmp / "report.json").write_text(json.dumps(report, indent=2, sort_keys=True))

    def slot_report(self, name: str) -> dict | None:
        path = self.root / "slots" / name / "report.json"
        return json.loads(path.read_text()) if path.is_file() else None

    def finish(self, slot_names: Iterable[str], meta: dict | None = None) -> Path:
        names = list(slot_names)
        for name in names:
            if not self.has_slot(name):
                raise AddresseeError(self.root / "slots" / name, "slot was never written")
        manifest = {"format": FORMAT, "slots": names, "meta": meta or {}}
        atomic_write_bytes(self.root / "store.json", json.dumps(manifest, indent=2, sort_keys=True).encode())
        return self.root


def write_store(root: str | Path, slots: Iterable[SlotData], meta: dict | None = None) -> Path:
    """Write a whole store atomically: built under a temporary name, renamed into place when complete."""
    root = Path(root)
    with atomic_dir(root) as tmp:
        writer = StoreWriter(tmp)
        names = []
        for slot in slots:
            writer.write_slot(slot)
            names.append(slot.name)
        writer.finish(names, meta)
    return root


# ----------------------------------------------------------------------------------------------- reading


class SequenceStore:
    """A validated, memory-mapped store. `sequences` has one row per sequence across all slots.

    `sequences.slot` is the slot's index in `slot_names` (fold k holds out slot k, method §7);
    `sequences.slot_name` its name; `sequences.row` the sequence's index inside its slot.
    """

    def __init__(self, root: str | Path):
        self.root = Path(root)
        manifest_path = self.root / "store.json"
        if not manifest_path.is_file():
            raise AddresseeError(self.root, "is not a sequence store (no store.json; an interrupted write?)")
        try:
            manifest = json.loads(manifest_path.read_text())
        except json.JSONDecodeError as err:
            raise AddresseeError(manifest_path, f"is not valid JSON ({err})") from None
        if manifest.get("format") != FORMAT:
            raise AddresseeError(manifest_path, f"format is {manifest.get('format')!r}, expected {FORMAT!r}")
        self.meta: dict = manifest.get("meta", {})
        self.slot_names: list[str] = list(manifest["slots"])
        if not self.slot_names:
            raise AddresseeError(manifest_path, "lists no slots")
        self.slots: list[SlotData] = [self._open_slot(name) for name in self.slot_names]
        tables = []
        for index, slot in enumerate(self.slots):
            table = slot.frames.iloc[::FRAMES_PER_SEQUENCE][list(SEQUENCE_COLUMNS)].reset_index(drop=True)
            table = table.rename(columns={"slot": "slot_name"})
            table.insert(0, "slot", index)
            table["row"] = np.arange(len(table))
            tables.append(table)
        self.sequences = pd.concat(tables, ignore_index=True)

    def _open_slot(self, name: str) -> SlotData:
        where = self.root / "slots" / name
        faces = _open_npy(where / "faces.npy")
        poses = _open_npy(where / "poses.npy")
        table_path = where / "frames.parquet"
        if not table_path.is_file():
            raise AddresseeError(table_path, "file is missing")
        try:
            frames = pd.read_parquet(table_path)
        except Exception as err:  # pyarrow raises several types for a damaged file
            raise AddresseeError(table_path, f"is not a readable Parquet table ({type(err).__name__})") from None
        return check_slot(SlotData(name, faces, poses, frames), where)

    def __len__(self) -> int:
        return len(self.sequences)

    def take(self, index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Faces uint8 [n, 10, 50, 50, 3] and poses float32 [n, 10, 18, 3] of `sequences` rows `index`,
        copied into memory in the order given."""
        index = np.asarray(index, dtype=np.int64)
        n, t = len(index), FRAMES_PER_SEQUENCE
        faces = np.empty((n, t, *FACE_SHAPE), dtype=np.uint8)
        poses = np.empty((n, t, *POSE_SHAPE), dtype=np.float32)
        slot_of = self.sequences["slot"].to_numpy()[index]
        row_of = self.sequences["row"].to_numpy()[index]
        for s in np.unique(slot_of):
            where = np.flatnonzero(slot_of == s)
            slot = self.slots[s]
            faces[where] = slot.faces.reshape(-1, t, *FACE_SHAPE)[row_of[where]]
            poses[where] = slot.poses.reshape(-1, t, *POSE_SHAPE)[row_of[where]]
        return faces, poses
