from __future__ import annotations

import cv2
import numpy as np
import pandas as pd
import pytest
from launcher import run_python

from addressee.data.augment import flip_poses
from addressee.data.reference import EXPORT_LABEL_FILE, export_reference, import_reference
from addressee.data.store import SequenceStore
from addressee.errors import AddresseeError

ADDRESSEES = {"NAO": 0, "PLEFT": 1, "PRIGHT": 2, "GROUP": 3}


def write_layout(root, with_flipped: bool = False, bad_label: str | None = None):
    """A reference-style dataset_slots/ with two slots; returns {slot: [(addressee, faces, poses)]}."""
    rng = np.random.default_rng(0)
    truth = {}
    for slot, plan in (("08", ["NAO", "PRIGHT", "PRIGHT", "GROUP"]), ("09", ["PLEFT", "NAO"])):
        (root / slot / "face_s").mkdir(parents=True)
        (root / slot / "pose_s").mkdir()
        rows, truth[slot] = [], []
        for seq, addressee in enumerate(plan):
            interval = seq // 2  # two sequences per utterance
            speaker = 1 + seq % 2 if slot == "08" else 2
            for variant in [False, True] if with_flipped and addressee in ("PLEFT", "PRIGHT") else [False]:
                faces, poses = [], []
                for k in range(10):
                    msec = 1000 * seq + 80 * k
                    tag = "_flipped" if variant else ""
                    stem = f"slot{slot}_sp{speaker}_add{addressee}_video_frame_msec_{msec}{tag}"
                    face = rng.integers(0, 256, (50, 50, 3), dtype=np.uint8)
                    cv2.imwrite(str(root / slot / "face_s" / f"face_speaker_{stem}.jpg"), face)
                    pose = rng.uniform(-1, 1, (18, 3)).astype(np.float32)
                    pose[:, 2] = rng.uniform(0.1, 1, 18)
                    np.save(root / slot / "pose_s" / f"pose_speaker_{stem}.npy", pose)
                    faces.append(
                        cv2.cvtColor(
                            cv2.imread(str(root / slot / "face_s" / f"face_speaker_{stem}.jpg")), cv2.COLOR_BGR2RGB
                        )
                    )
                    poses.append(pose)
                    name = {"PLEFT": "PRIGHT", "PRIGHT": "PLEFT"}[addressee] if variant else addressee
                    name = bad_label if (bad_label and seq == 1) else name
                    rows.append(
                        {
                            "index": len(rows),
                            "LABEL": ADDRESSEES.get(addressee),
                            "ADDRESSEE": name,
                            "SEQUENCE": seq + (100 if variant else 0),
                            "SLOT": slot,
                            "SPEAKER": speaker,
                            "N_INTERVAL": interval,
                            "FRAME_MSEC": msec,
                            "FACE_SPEAKER": f"face_speaker_{stem}.jpg",
                            "POSE_SPEAKER": f"pose_speaker_{stem}.npy",
                        }
                    )
                truth[slot].append((addressee, variant, np.stack(faces), np.stack(poses)))
        name = "lstm_label_augmented_no_doubles.csv" if with_flipped else "lstm_label_no_doubles.csv"
        pd.DataFrame(rows).to_csv(root / slot / name, sep="\t", index=False)
    return truth


def test_import_flips_the_project_way(tmp_path):
    truth = write_layout(tmp_path / "dataset_slots")
    import_reference(tmp_path / "dataset_slots", tmp_path / "store", quiet=True)
    store = SequenceStore(tmp_path / "store")
    assert store.slot_names == ["08", "09"]
    seq = store.sequences
    s08 = seq[seq["slot_name"] == "08"]
    assert s08["addressee"].tolist() == ["ROBOT", "RIGHT", "RIGHT", "GROUP", "LEFT", "LEFT"]
    assert s08["flipped"].tolist() == [False] * 4 + [True] * 2
    assert s08["position"].tolist()[:4] == [0, 1, 0, 1]
    assert s08["speaker"].tolist()[:2] == ["08-sp1", "08-sp2"]  # speaker ids made unique across slots
    faces, poses = store.take(s08.index.to_numpy())
    for i, (_, _, f, p) in enumerate(truth["08"]):
        np.testing.assert_array_equal(faces[i], f)
        np.testing.assert_array_equal(poses[i], p)
    np.testing.assert_array_equal(poses[4], flip_poses(truth["08"][1][3], swap_keypoints=True))
    np.testing.assert_array_equal(faces[4], truth["08"][1][2][:, :, ::-1])
    frames = store.slots[0].frames
    assert frames["time_ms"].iloc[:10].tolist() == [80 * k for k in range(10)]


def test_import_keeps_the_references_own_flips(tmp_path):
    write_layout(tmp_path / "dataset_slots", with_flipped=True)
    import_reference(
        tmp_path / "dataset_slots", tmp_path / "store", label_file="lstm_label_augmented_no_doubles.csv", quiet=True
    )
    seq = SequenceStore(tmp_path / "store").sequences
    assert len(seq) == 6 + 3  # 2 flipped copies in slot 08, 1 in 09: nothing flipped twice
    flipped = seq[seq["flipped"]]
    assert flipped["addressee"].tolist() == ["LEFT", "LEFT", "RIGHT"]
    assert not set(zip(flipped["slot"], flipped["utterance"], strict=True)) & set(
        zip(seq[~seq["flipped"]]["slot"], seq[~seq["flipped"]]["utterance"], strict=True)
    )


def test_unknown_addressee_names_the_file(tmp_path):
    write_layout(tmp_path / "dataset_slots", bad_label="PAINTING")
    with pytest.raises(AddresseeError, match=r"08/lstm_label_no_doubles.csv: unknown addressee\(s\) \['PAINTING'\]"):
        import_reference(tmp_path / "dataset_slots", tmp_path / "store", quiet=True)
    assert not (tmp_path / "store").exists()  # nothing half written


@pytest.mark.slow
def test_missing_face_file_is_one_line_through_the_cli(tmp_path):
    write_layout(tmp_path / "dataset_slots")
    victim = sorted((tmp_path / "dataset_slots" / "09" / "face_s").iterdir())[3]
    victim.unlink()
    result = run_python(
        "-m", "addressee.data", "import-reference", str(tmp_path / "dataset_slots"), str(tmp_path / "store")
    )
    assert result.returncode == 2
    assert result.stderr.strip().splitlines()[-1] == f"error: {victim}: face image is missing or not a readable image"
    assert not (tmp_path / "store").exists()


def test_export_round_trips_through_the_importer(tiny_store, tmp_path):
    written = export_reference(tiny_store, tmp_path / "dataset_slots", quiet=True)
    original = SequenceStore(tiny_store)
    assert written == original.sequences.groupby("slot_name", sort=False).size().to_dict()
    import_reference(tmp_path / "dataset_slots", tmp_path / "back", label_file=EXPORT_LABEL_FILE, quiet=True)
    back = SequenceStore(tmp_path / "back")
    assert back.slot_names == original.slot_names
    for ours, theirs in zip(original.slots, back.slots, strict=True):
        same = ["slot", "utterance", "position", "frame", "time_ms", "addressee", "flipped"]
        pd.testing.assert_frame_equal(theirs.frames[same], ours.frames[same])
        # The reference numbers sequences per slot and speakers 1, 2 within a slot.
        assert (theirs.frames["sequence"].to_numpy() == np.arange(len(ours.frames)) // 10).all()
        assert (theirs.frames["speaker"] == ours.frames["speaker"].str.replace("-person", "-sp")).all()
        np.testing.assert_array_equal(theirs.poses, ours.poses)
        error = np.abs(theirs.faces.astype(np.int16) - ours.faces.astype(np.int16))
        assert error.max() <= 8 and error.mean() < 1.0  # JPEG at quality 100, no chroma subsampling


def test_export_for_three_classes_is_what_the_reference_reads(tiny_store, tmp_path):
    export_reference(tiny_store, tmp_path / "ds", "labels_3.csv", addressees=("ROBOT", "LEFT", "RIGHT"), quiet=True)
    original = SequenceStore(tiny_store).sequences
    for name in original["slot_name"].unique():
        table = pd.read_csv(tmp_path / "ds" / name / "labels_3.csv", sep="\t", index_col="index")
        expected = original[(original["slot_name"] == name) & (original["addressee"] != "GROUP")]
        assert len(table) == 10 * len(expected)
        assert table["SEQUENCE"].tolist() == [k // 10 for k in range(len(table))]  # what join_slot counts on
        assert set(table["LABEL"]) <= {0, 1, 2}
        assert (table["LABEL"] == table["ADDRESSEE"].map(ADDRESSEES)).all()
        flipped = table["FACE_SPEAKER"].str.endswith("_flipped.jpg")
        assert flipped.sum() == 10 * expected["flipped"].sum()
        assert all((tmp_path / "ds" / name / "pose_s" / f).is_file() for f in table["POSE_SPEAKER"])
        assert table["FACE_SPEAKER"].is_unique  # overlapping sequences get files of their own


def test_export_of_an_unknown_addressee_writes_nothing(tiny_store, tmp_path):
    with pytest.raises(AddresseeError, match=r"unknown addressee\(s\) \['NAO'\]"):
        export_reference(tiny_store, tmp_path / "ds", addressees=("NAO",), quiet=True)
    assert not (tmp_path / "ds").exists()
