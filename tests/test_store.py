from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from launcher import run_python

from addressee.data.store import FRAME_COLUMNS, SequenceStore, SlotData, StoreWriter, write_store
from addressee.errors import AddresseeError


def make_slot(name: str, n_sequences: int, rng: np.random.Generator, addressee: str = "ROBOT") -> SlotData:
    f = n_sequences * 10
    poses = rng.uniform(-1, 1, (f, 18, 3)).astype(np.float32)
    poses[..., 2] = rng.uniform(0, 1, (f, 18))
    rows = [
        (name, f"{name}-p1", s // 2, s, s % 2, k, 1000 + 80 * (10 * s + k), addressee, False)
        for s in range(n_sequences)
        for k in range(10)
    ]
    frames = pd.DataFrame(rows, columns=list(FRAME_COLUMNS)).astype(FRAME_COLUMNS)
    return SlotData(name, rng.integers(0, 256, (f, 50, 50, 3), dtype=np.uint8), poses, frames)


@pytest.fixture
def store_dir(tmp_path):
    rng = np.random.default_rng(0)
    slots = [make_slot("a", 3, rng), make_slot("b", 2, rng, "LEFT")]
    write_store(tmp_path / "s", slots, {"kind": "test"})
    return tmp_path / "s", slots


def test_round_trip(store_dir):
    root, slots = store_dir
    store = SequenceStore(root)
    assert store.slot_names == ["a", "b"] and store.meta == {"kind": "test"} and len(store) == 5
    for written, read in zip(slots, store.slots, strict=True):
        np.testing.assert_array_equal(written.faces, read.faces)
        np.testing.assert_array_equal(written.poses, read.poses)
        pd.testing.assert_frame_equal(written.frames, read.frames)
    assert isinstance(store.slots[0].faces, np.memmap)
    faces, poses = store.take(np.array([4, 0]))  # slot b's 2nd sequence, then slot a's first
    np.testing.assert_array_equal(faces[0], slots[1].faces[10:20])
    np.testing.assert_array_equal(poses[1], slots[0].poses[:10])
    assert store.sequences["slot"].tolist() == [0, 0, 0, 1, 1]


def test_write_is_atomic_and_replaces(store_dir, tmp_path):
    root, _ = store_dir
    write_store(root, [make_slot("c", 1, np.random.default_rng(1))])
    assert SequenceStore(root).slot_names == ["c"]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporaries left


def test_interrupted_writer_leaves_no_store(tmp_path):
    writer = StoreWriter(tmp_path / "s")
    writer.write_slot(make_slot("a", 1, np.random.default_rng(0)))
    with pytest.raises(AddresseeError, match="no store.json"):
        SequenceStore(tmp_path / "s")  # finish() never ran
    assert writer.has_slot("a") and not writer.has_slot("b")


def _one_line_error(root) -> str:
    with pytest.raises(AddresseeError) as info:
        SequenceStore(root)
    message = str(info.value)
    assert "\n" not in message
    return message


def test_truncated_array(store_dir):
    root, _ = store_dir
    path = root / "slots" / "a" / "faces.npy"
    path.write_bytes(path.read_bytes()[:-100])
    message = _one_line_error(root)
    assert str(path) in message and "truncated" in message


def test_unknown_label(store_dir):
    root, _ = store_dir
    path = root / "slots" / "b" / "frames.parquet"
    frames = pd.read_parquet(path)
    frames["addressee"] = "PAINTING"
    frames.to_parquet(path, index=False)
    message = _one_line_error(root)
    assert str(path) in message and "PAINTING" in message


def test_nan_pose(store_dir):
    root, _ = store_dir
    path = root / "slots" / "a" / "poses.npy"
    poses = np.load(path)
    poses[12, 3, 0] = np.nan
    np.save(path, poses)
    message = _one_line_error(root)
    assert str(path) in message and "frame 12" in message and "NaN" in message


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (lambda p: p.__setitem__((0, 0, 0), 1.5), "|x| or |y| > 1"),
        (lambda p: p.__setitem__((0, 0, 2), -0.1), "confidence"),
    ],
)
def test_pose_ranges(store_dir, edit, needle):
    root, _ = store_dir
    path = root / "slots" / "a" / "poses.npy"
    poses = np.load(path)
    edit(poses)
    np.save(path, poses)
    assert needle in _one_line_error(root)


def test_wrong_dtype_and_broken_sequence(store_dir):
    root, _ = store_dir
    path = root / "slots" / "a" / "faces.npy"
    np.save(path, np.load(path).astype(np.float32))
    assert "dtype is float32" in _one_line_error(root)
    np.save(path, np.load(path).astype(np.uint8))
    table = root / "slots" / "a" / "frames.parquet"
    frames = pd.read_parquet(table)
    frames.loc[3, "addressee"] = "LEFT"
    frames.to_parquet(table, index=False)
    assert "changes inside a sequence" in _one_line_error(root)


@pytest.mark.slow
def test_cli_reports_one_line(store_dir):
    root, _ = store_dir
    (root / "slots" / "a" / "poses.npy").write_bytes(b"garbage")
    result = run_python("-m", "addressee.data", "summary", "data=store", f"data.path={root}")
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "poses.npy" in lines[0]
