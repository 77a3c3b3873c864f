from __future__ import annotations

import json
import shutil

import numpy as np
import pandas as pd
import pytest
from launcher import run_python

from addressee.config import compose
from addressee.data.store import SequenceStore
from addressee.data.synthetic import SyntheticConfig, synthetic_store
from addressee.data.synthetic.raw import write_raw_corpus
from addressee.errors import AddresseeError
from addressee.preprocess.pipeline import preprocess, print_summary

RAW = SyntheticConfig(seed=0, scale=0.15, n_slots=2)


@pytest.fixture(scope="session")
def raw_corpus(tmp_path_factory):
    return write_raw_corpus(RAW, tmp_path_factory.mktemp("raw") / "corpus", quiet=True, sound=False)  # none read


def config(root, output, *overrides):
    return compose([f"corpus.root={root}", f"output={output}", *overrides], config_name="preprocess")


@pytest.mark.slow
@pytest.mark.parametrize("fmt", ["vernissage_xml", "csv", "elan"])
def test_same_sequences_as_the_direct_path(raw_corpus, tmp_path, fmt):
    summary = preprocess(config(raw_corpus, tmp_path / "store", f"annotations.format={fmt}"), quiet=True)
    direct = SequenceStore(synthetic_store(RAW, cache=tmp_path / "cache", quiet=True))
    store = SequenceStore(tmp_path / "store")
    assert store.slot_names == direct.slot_names
    for a, b in zip(direct.slots, store.slots, strict=True):
        np.testing.assert_array_equal(a.faces, b.faces)
        np.testing.assert_array_equal(a.poses, b.poses)
        pd.testing.assert_frame_equal(a.frames, b.frames)
    saved = json.loads((tmp_path / "store" / "preprocess_summary.json").read_text())
    assert saved["total"] == summary["total"] and summary["total"]["dropped"]["too short"] > 0
    generated = json.loads((direct.root / "generation.json").read_text())  # the direct path's own drop counts
    assert summary["total"]["dropped"]["too short"] == generated["dropped_short"]
    assert summary["total"]["dropped"]["missing face"] == generated["dropped_missing_face"]


def test_raw_annotations_hold_every_planned_utterance(raw_corpus):
    from addressee.data.synthetic.corpus import _slot_setup

    for index in range(RAW.n_slots):
        plan = _slot_setup(RAW, index)[2]
        table = pd.read_csv(raw_corpus / f"slot{index:02d}" / "utterances.csv")
        assert ((table["end_ms"] - table["start_ms"]) // 80).tolist() == [n for _, _, n in plan]


def one_slot(raw_corpus, tmp_path):
    root = tmp_path / "corpus"
    shutil.copytree(raw_corpus / "slot00", root / "slot00")
    return root, root / "slot00"


@pytest.mark.slow
def test_each_drop_rule_is_counted(raw_corpus, tmp_path):
    root, slot = one_slot(raw_corpus, tmp_path)
    before = preprocess(config(root, tmp_path / "before", "annotations.format=csv"), quiet=True)["total"]["dropped"]
    table = pd.read_csv(slot / "utterances.csv")
    long = table[(table["end_ms"] - table["start_ms"]) >= 800].index
    a, b = long[:2]
    table.loc[a, "addressee"] = "PAINTING"  # unknown label
    # missing pose: the JSON of one frame of utterance b is gone
    (slot / "openpose" / f"naovideo_{table.loc[b, 'start_ms'] // 80 + 2:012d}_keypoints.json").unlink()

    # missing face: the speaker's nose is undetected in one frame of utterance c: the first later long
    # utterance whose frame holds exactly the two people (a ghost detection makes the speaker ambiguous)
    # with the speaker's nose detected
    def frame_of(utterance: int):
        return slot / "openpose" / f"naovideo_{table.loc[utterance, 'start_ms'] // 80 + 1:012d}_keypoints.json"

    def speaker_with_a_nose(utterance: int) -> int | None:
        people = json.loads(frame_of(utterance).read_text())["people"] if frame_of(utterance).is_file() else []
        if len(people) != 2:
            return None
        side = 0 if table.loc[utterance, "speaker"] == "person1" else 1
        xs = [p["pose_keypoints_2d"][3] for p in people]  # neck x (index 1) orders them
        speaker = int(np.argsort(xs)[side])
        return speaker if people[speaker]["pose_keypoints_2d"][2] > 0 else None

    c = next((u for u in long[2:] if speaker_with_a_nose(u) is not None), None)
    assert c is not None, "no later long utterance of slot00 has a frame of two people, the speaker's nose seen"
    path, speaker = frame_of(c), speaker_with_a_nose(c)
    people = json.loads(path.read_text())
    people["people"][speaker]["pose_keypoints_2d"][2] = 0.0
    path.write_text(json.dumps(people))
    end = int(table["end_ms"].max())
    extra = pd.DataFrame(
        [
            {
                "speaker": "person1",
                "start_ms": end + 10_000,
                "end_ms": end + 11_000,
                "addressee": "ROBOT",
            },  # past the end
            {"speaker": "person2", "start_ms": end + 400, "end_ms": end + 640, "addressee": "ROBOT"},  # 3 frames
            # found speech's lone speaker (speakers.md): no place in a two-person corpus
            {"speaker": "alone", "start_ms": 0, "end_ms": 800, "addressee": "ROBOT"},
        ]
    )
    pd.concat([table, extra]).to_csv(slot / "utterances.csv", index=False)
    summary = preprocess(config(root, tmp_path / "store", "annotations.format=csv"), quiet=True)
    added = {reason: n - before[reason] for reason, n in summary["total"]["dropped"].items()}
    # one of each: on top of what the unmodified slot already drops (the corpus has missed noses too)
    assert added == {
        "too short": 1,
        "missing face": 1,
        "missing pose": 1,
        "unknown label": 1,
        "outside the video": 1,
        "one person in view": 1,
    }
    assert summary["slots"]["slot00"]["unknown_labels"] == {"'PAINTING'": 1}


@pytest.mark.slow
def test_rerun_skips_finished_slots_and_redoes_interrupted(raw_corpus, tmp_path, capsys):
    cfg = config(raw_corpus, tmp_path / "store", "annotations.format=csv")
    preprocess(cfg, quiet=True)
    kept = (tmp_path / "store" / "slots" / "slot00" / "faces.npy").stat().st_mtime_ns
    shutil.rmtree(tmp_path / "store" / "slots" / "slot01")  # as if interrupted before slot01 landed
    (tmp_path / "store" / "slots" / ".slot01.tmp-999").mkdir()  # and a half-written leftover
    summary = preprocess(cfg)
    out = capsys.readouterr().out
    assert "slot00: already in the store (same files and settings), kept" in out and "slot01: already" not in out
    assert summary["processed"] == ["slot01"]
    summary = preprocess(cfg, quiet=True)  # everything kept: no rate made of nothing
    print_summary(summary, str(tmp_path / "store"))
    out = capsys.readouterr().out
    assert "2 slots kept from an earlier run" in out and "frames/s" not in out
    assert (tmp_path / "store" / "slots" / "slot00" / "faces.npy").stat().st_mtime_ns == kept
    assert len(SequenceStore(tmp_path / "store").slot_names) == 2


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (lambda s, k: (s / "naovideo.avi").write_bytes(b"not a video"), "naovideo.avi: is not a readable video"),
        (lambda s, k: (s / "naovideo.avi").unlink(), "naovideo.avi: video file is missing"),
        (lambda s, k: (s / "utterances.csv").unlink(), "utterances.csv: annotation file is missing"),
        (
            lambda s, k: (s / "openpose" / f"naovideo_{k:012d}_keypoints.json").write_text("{oops"),
            "is not readable JSON",
        ),
        (
            lambda s, k: (s / "openpose" / f"naovideo_{k:012d}_keypoints.json").write_text(
                json.dumps({"people": [{"pose_keypoints_2d": [1.0] * 30}] * 2})
            ),
            "a person has 10 keypoints",
        ),
        (
            lambda s, k: (s / "utterances.csv").write_text(
                "speaker,start_ms,end_ms,addressee\nperson1,0,800,ROBOT\nperson1,400,1200,ROBOT\n"
            ),
            "utterances of speaker 'person1' overlap",
        ),
        (lambda s, k: (s / "utterances.csv").write_text("speaker,start_ms,end_ms,addressee\n"), "is an empty slot"),
    ],
)
def test_bad_input_is_one_line_naming_the_file(raw_corpus, tmp_path, damage, message):
    root, slot = one_slot(raw_corpus, tmp_path)
    table = pd.read_csv(slot / "utterances.csv")
    long = table[(table["end_ms"] - table["start_ms"]) >= 400].iloc[0]
    damage(slot, int(long["start_ms"]) // 80 + 1)  # a frame the preprocessing reads
    with pytest.raises(AddresseeError, match=message) as info:
        preprocess(config(root, tmp_path / "store", "annotations.format=csv"), quiet=True)
    assert "\n" not in str(info.value) and str(root) in str(info.value)
    assert not (tmp_path / "store" / "store.json").exists()  # nothing that looks complete


@pytest.mark.slow
def test_cli_help_and_error_exit(raw_corpus, tmp_path):
    result = run_python("-m", "addressee.preprocess", "--help")
    assert result.returncode == 0 and "annotations" in result.stdout and "corpus" in result.stdout
    result = run_python("-m", "addressee.preprocess", f"corpus.root={tmp_path / 'nowhere'}", f"output={tmp_path / 's'}")
    assert result.returncode == 2
    assert result.stderr.strip().splitlines()[-1] == f"error: {tmp_path / 'nowhere'}: corpus folder is missing"


@pytest.mark.slow
def test_a_slot_made_from_other_inputs_is_redone(raw_corpus, tmp_path, capsys):
    """Preprocess, change a slot's utterances.csv, rerun into the same store: that slot is redone with the
    new labels, the other kept; a changed setting redoes every slot."""
    root = tmp_path / "corpus"
    shutil.copytree(raw_corpus, root)
    cfg = config(root, tmp_path / "store", "annotations.format=csv")
    preprocess(cfg, quiet=True)
    table = pd.read_csv(root / "slot01" / "utterances.csv")
    table["addressee"] = "ROBOT"
    table.to_csv(root / "slot01" / "utterances.csv", index=False)
    capsys.readouterr()
    preprocess(cfg)
    out = capsys.readouterr().out
    assert "slot00: already in the store" in out
    assert "slot01: in the store, but made from other files or settings: redone" in out
    store = SequenceStore(tmp_path / "store")
    labels = store.sequences.loc[store.sequences["slot_name"] == "slot01", "addressee"]
    assert set(labels) == {"ROBOT"}
    preprocess(config(root, tmp_path / "store", "annotations.format=csv", "flip.swap_keypoints=false"))
    assert capsys.readouterr().out.count("redone") == 2


def test_a_folder_that_is_not_a_store_is_refused(raw_corpus, tmp_path):
    """Neither empty nor a store → one line naming the foreign file, and nothing touched."""
    out = tmp_path / "U"
    (out / "slots" / "slot00").mkdir(parents=True)
    (out / "slots" / "slot00" / "mine.txt").write_text("x")
    (out / "preprocess_summary.json").write_text("mine")
    with pytest.raises(AddresseeError, match="mine.txt: is not part of a sequence store") as info:
        preprocess(config(raw_corpus, out, "annotations.format=csv"), quiet=True)
    assert "\n" not in str(info.value)
    assert (out / "slots" / "slot00" / "mine.txt").read_text() == "x"
    assert (out / "preprocess_summary.json").read_text() == "mine"
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "todo.md").write_text("x")
    with pytest.raises(AddresseeError, match="todo.md: is not part of a sequence store"):
        preprocess(config(raw_corpus, tmp_path / "notes", "annotations.format=csv"), quiet=True)


@pytest.mark.slow
def test_parallel_jobs_report_the_same_error_as_one_job(raw_corpus, tmp_path):
    """A 0-byte video in one slot: `jobs=2` names the file in one line, as `jobs=1` does."""
    root = tmp_path / "corpus"
    shutil.copytree(raw_corpus, root)
    (root / "slot01" / "naovideo.avi").write_bytes(b"")
    messages = []
    for jobs in (1, 2):
        out = tmp_path / f"s{jobs}"
        command = ["-m", "addressee.preprocess", f"corpus.root={root}", f"output={out}", "annotations.format=csv",
                   f"jobs={jobs}"]  # fmt: skip
        done = run_python(*command)
        assert done.returncode == 2, done.stderr[-2000:]
        messages.append(done.stderr.strip().splitlines()[-1])
        assert "Traceback" not in done.stderr
    assert messages[0] == messages[1] and "slot01/naovideo.avi" in messages[0]
    done = run_python(*command[:-1], "jobs=abc")
    assert (
        done.returncode == 2
        and done.stderr.strip().splitlines()[-1] == "error: jobs: must be a number of processes ≥ 1, not 'abc'"
    )


def test_a_full_disk_leaves_no_half_written_slot(raw_corpus, tmp_path, monkeypatch):
    """ENOSPC while saving a slot: one line saying so, naming the slot, and no temporary folder left."""
    import errno

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr("addressee.data.store.np.save", full)
    with pytest.raises(AddresseeError, match="slot00: no space left on the device while writing"):
        preprocess(config(raw_corpus, tmp_path / "store", "annotations.format=csv"), quiet=True)
    assert not [p for p in (tmp_path / "store" / "slots").iterdir() if p.name.startswith(".")]
