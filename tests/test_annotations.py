from __future__ import annotations

import json

import numpy as np
import pytest

from addressee.data.annotations import (
    Utterance,
    read_utterance_csv,
    read_vernissage_xml,
    utterances_from_entries,
)
from addressee.errors import AddresseeError
from addressee.perception.vision.openpose import BODY25_TO_COCO18, read_openpose_json


def entries(*runs):
    """runs: (start_ms, n_entries, label) → 40 ms entries."""
    times, labels = [], []
    for start, n, label in runs:
        times += [start + 40 * k for k in range(n)]
        labels += [label] * n
    return np.array(times), labels


def test_runs_gaps_rounding_and_drops():
    times, labels = entries(
        (0, 5, "NAO"),  # 200 ms → rounded up to 240 ms (3 frames)
        (200, 3, "PLEFT"),  # change of addressee ends the run: 120 ms → 160
        (400, 1, "NAO"),  # 40 ms: too short
        (1000, 4, "GROUP"),
        (1200, 4, "GROUP"),  # a 40 ms gap (1160 missing) is a pause: a new utterance
        (2000, 6, "NOLABEL"),  # silence
        (3000, 2, "PAINTING"),  # unknown name: counted
    )
    utterances, drops = utterances_from_entries("person1", times, labels)
    assert utterances == [
        Utterance("person1", 0, 240, "ROBOT"),
        Utterance("person1", 200, 360, "LEFT"),
        Utterance("person1", 1000, 1160, "GROUP"),
        Utterance("person1", 1200, 1360, "GROUP"),
    ]
    assert drops["too short"] == 1 and drops["unknown label"] == 1 and drops["unknown label 'PAINTING'"] == 1
    assert utterances[0].n_frames == 3 and utterances[0].frame_times().tolist() == [40, 120, 200]


def test_vernissage_xml(tmp_path):
    xml = tmp_path / "annotations_person1.xml"
    body = "".join(
        f"<frame><timestamp>{i}</timestamp><milliseconds>{40 * i}</milliseconds>"
        f"<speech><utterance>hello</utterance><addressee>{'NAO' if i < 4 else 'NOLABEL'}</addressee></speech></frame>"
        for i in range(8)
    )
    xml.write_text(f"<annotations>{body}</annotations>")
    times, labels = read_vernissage_xml(xml)
    assert times.tolist() == [40 * i for i in range(8)] and labels[:4] == ["NAO"] * 4
    utterances, _ = utterances_from_entries("person1", times, labels)
    assert utterances == [Utterance("person1", 0, 160, "ROBOT")]
    xml.write_text("<annotations><frame>")
    with pytest.raises(AddresseeError, match="annotations_person1.xml: is not readable XML"):
        read_vernissage_xml(xml)


def test_csv_utterances_mapping_and_overlap(tmp_path):
    path = tmp_path / "utterances.csv"
    path.write_text(
        "speaker,start_ms,end_ms,addressee\nanna,0,500,robot\nanna,600,650,robot\nben,0,900,anna\nben,900,1000,moon\n"
    )
    mapping = {"robot": "ROBOT", "anna": "LEFT"}
    utterances, drops = read_utterance_csv(path, mapping)
    assert utterances == [Utterance("anna", 0, 560, "ROBOT"), Utterance("ben", 0, 960, "LEFT")]
    assert drops["too short"] == 1 and drops["unknown label"] == 1
    path.write_text("speaker,start_ms,end_ms,addressee\nanna,0,500,robot\nanna,400,900,robot\n")
    with pytest.raises(AddresseeError, match="utterances of speaker 'anna' overlap"):
        read_utterance_csv(path, mapping)


def write_json(path, people):
    path.write_text(json.dumps({"version": 1.3, "people": [{"pose_keypoints_2d": p} for p in people]}))


def test_openpose_coco_body25_and_normalised(tmp_path):
    rng = np.random.default_rng(0)
    body25 = rng.uniform(1, 600, (25, 3))
    body25[:, 2] = rng.uniform(0.1, 1, 25)
    body25[3, 2] = 0.0  # undetected: must come back as (0, 0, 0)
    coco = body25[BODY25_TO_COCO18]
    write_json(tmp_path / "a_keypoints.json", [body25.ravel().tolist(), coco.ravel().tolist()])
    first, second = read_openpose_json(tmp_path / "a_keypoints.json", 640, 480)
    np.testing.assert_allclose(first, second)
    assert first[8].tolist() == pytest.approx(body25[9].tolist())  # COCO RHip = BODY_25 RHip (9), not MidHip (8)
    assert (first[3] == 0).all()
    norm = np.array([[-1.0, -1.0, 0.9], [1.0, 1.0, 0.8]] + [[0, 0, 0]] * 16)
    write_json(tmp_path / "n_keypoints.json", [norm.ravel().tolist()])
    (pose,) = read_openpose_json(tmp_path / "n_keypoints.json", 640, 480, normalised=True)
    assert pose[0, :2].tolist() == [0, 0] and pose[1, :2].tolist() == [639, 479]


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("{not json", "is not readable JSON"),
        (json.dumps({"people": [{"pose_keypoints_2d": [0.0] * 60}]}), "a person has 20 keypoints"),
        (json.dumps({"persons": []}), "has no 'people' list"),
    ],
)
def test_openpose_bad_input_is_one_line(tmp_path, content, message):
    path = tmp_path / "frame_000001_keypoints.json"
    path.write_text(content)
    with pytest.raises(AddresseeError, match=message) as info:
        read_openpose_json(path, 640, 480)
    assert str(path) in str(info.value) and "\n" not in str(info.value)
