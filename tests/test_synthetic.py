from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest
from helpers import child_processes
from tqdm import tqdm

from addressee.data.store import SequenceStore
from addressee.data.synthetic import SyntheticConfig, generate, synthetic_store
from addressee.data.synthetic.parallel import render_in_workers
from addressee.errors import AddresseeError
from tests.conftest import TINY


def test_same_seed_same_arrays(tiny_store, tmp_path):
    again = SequenceStore(synthetic_store(TINY, cache=tmp_path, quiet=True))
    first = SequenceStore(tiny_store)
    for a, b in zip(first.slots, again.slots, strict=True):
        np.testing.assert_array_equal(a.faces, b.faces)
        np.testing.assert_array_equal(a.poses, b.poses)
        pd.testing.assert_frame_equal(a.frames, b.frames)


@pytest.mark.slow  # starts two worker processes
def test_slots_rendered_by_worker_processes_make_the_same_store_byte_for_byte(tiny_store, tmp_path):
    totals = generate(TINY, tmp_path / "store", quiet=True, jobs=2)
    made = {p.relative_to(tmp_path / "store"): p.read_bytes() for p in (tmp_path / "store").rglob("*") if p.is_file()}
    kept = {p.relative_to(tiny_store): p.read_bytes() for p in tiny_store.rglob("*") if p.is_file()}
    counted_alone = json.loads(kept.pop(next(p for p in kept if p.name == "generation.json")))  # synthetic_store's
    assert made.keys() == kept.keys() and len(made) == 1 + 3 * TINY.n_slots
    assert all(made[p] == kept[p] for p in made)
    del totals["seconds"], counted_alone["seconds"]
    assert totals == counted_alone and totals["frames_rendered"] > 0  # the slots' reports, summed alike


@pytest.mark.slow  # starts worker processes
def test_a_worker_process_failing_fails_the_generation_with_its_reason(tmp_path):
    bad = SyntheticConfig(scale=0.05, n_slots=2)
    object.__setattr__(bad, "abutting", 2.0)  # what the worker's own SyntheticConfig refuses
    with tqdm(disable=True) as bar, pytest.raises(AddresseeError, match="abutting: is 2.0; expected a share"):
        render_in_workers(bad, tmp_path, 2, bar)
    (tmp_path / "a-file").write_text("")
    with tqdm(disable=True) as bar, pytest.raises(RuntimeError, match=r"(?s)slots \[0\] exited with 1.*NotADirectory"):
        render_in_workers(SyntheticConfig(scale=0.05, n_slots=1), tmp_path / "a-file", 1, bar)


WORKER = render_in_workers.__module__  # a corpus worker runs `python -m` this module


@pytest.mark.slow  # starts a process that starts two
def test_a_signal_while_workers_render_leaves_no_store_and_no_worker(tmp_path):
    code = (
        "import signal, sys\n"
        "def stop(*_): raise KeyboardInterrupt\n"
        "signal.signal(signal.SIGTERM, stop)\n"
        "from addressee.data.synthetic import SyntheticConfig, generate\n"
        "generate(SyntheticConfig(scale=0.5, n_slots=2), sys.argv[1], quiet=True, jobs=2)\n"
    )
    caller = subprocess.Popen([sys.executable, "-c", code, str(tmp_path / "store")], stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while len(child_processes(caller, WORKER)) < 2 and caller.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    workers = child_processes(caller, WORKER)
    assert len(workers) == 2, "the two workers never ran"
    caller.send_signal(signal.SIGTERM)
    _, err = caller.communicate(timeout=30)
    assert caller.returncode != 0 and "KeyboardInterrupt" in err
    assert not [w for w in workers if w.is_running()]  # stopped and reaped by the caller
    assert os.listdir(tmp_path) == []  # neither the store nor its temporary folder


def test_generation_needs_one_process_or_more(tmp_path):
    with pytest.raises(AddresseeError, match="jobs: is 0; expected 1 or more"):
        generate(TINY, tmp_path / "store", quiet=True, jobs=0)
    assert not (tmp_path / "store").exists()


def test_other_seed_other_corpus(tiny_store, tmp_path):
    other = SequenceStore(synthetic_store(dataclasses.replace(TINY, seed=1, n_slots=1), cache=tmp_path, quiet=True))
    assert not np.array_equal(other.slots[0].poses[:10], SequenceStore(tiny_store).slots[0].poses[:10])


def test_cached_until_parameters_change(tiny_store):
    stamp = (tiny_store / "store.json").stat().st_mtime_ns
    assert synthetic_store(TINY, cache=tiny_store.parent, quiet=True) == tiny_store
    assert (tiny_store / "store.json").stat().st_mtime_ns == stamp
    assert SyntheticConfig(scale=0.15, n_slots=3, swap_keypoints=False).key() != TINY.key()


def test_structure_like_vernissage(tiny_store):
    store = SequenceStore(tiny_store)
    seq = store.sequences
    assert set(seq["addressee"]) == {"ROBOT", "LEFT", "RIGHT", "GROUP"}
    assert seq.groupby("slot")["speaker"].nunique().eq(2).all()
    original = seq[~seq["flipped"]]
    counts = original["addressee"].value_counts()
    assert counts["ROBOT"] > max(counts["LEFT"], counts["RIGHT"], counts["GROUP"])  # ROBOT-dominant before flipping
    per_utterance = original.groupby(["slot", "utterance"]).size()
    assert per_utterance.min() == 1 and per_utterance.max() >= 3  # utterances span 1 to many sequences
    # the left person never addresses LEFT (before flipping): position in the image matters
    first = store.slots[0]
    poses = np.asarray(first.poses).reshape(-1, 10, 18, 3)
    rows = first.frames.iloc[::10]
    neck_x = poses[:, 0, 1, 0]
    left_speaker = rows["speaker"].str.endswith("person1").to_numpy() & ~rows["flipped"].to_numpy()
    assert (neck_x[left_speaker] < 0).all() and (neck_x[~left_speaker & ~rows["flipped"].to_numpy()] > 0).all()
    assert set(rows["addressee"][left_speaker]) <= {"ROBOT", "RIGHT", "GROUP"}
    missing = float((np.asarray(first.poses)[..., 2] == 0).mean())
    assert 0.0 < missing < 0.5
