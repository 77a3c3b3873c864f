"""Serving: the streaming estimator against the offline path, its timing rules, bad input, and the
`python -m addressee.estimate` command end to end."""

from __future__ import annotations

import json
import shutil
import threading
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import psutil
import pytest
import torch
from helpers import two_people
from launcher import run_python

from addressee.config import compose
from addressee.data.store import SequenceStore
from addressee.data.synthetic import SyntheticConfig
from addressee.data.synthetic.raw import write_raw_corpus
from addressee.errors import AddresseeError
from addressee.evaluation.metrics import score, vote
from addressee.models import build_model
from addressee.models.loading import load_network, untrained_run
from addressee.models.split import split_network
from addressee.models.transform import InputTransform
from addressee.perception.vision.openpose import index_openpose, read_openpose_json
from addressee.preprocess.pipeline import preprocess
from addressee.serving import StreamingEstimator, estimate_columns
from addressee.serving.cli import estimate
from addressee.serving.recording import read_turns

RAW = SyntheticConfig(seed=0, scale=0.15, n_slots=1)
IMAGE_SIZE = 64  # a small face CNN: the same code, a fraction of the time


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    """One raw synthetic slot (video, OpenPose JSON, utterance CSV) and the store preprocessing makes of it."""
    root = write_raw_corpus(RAW, tmp_path_factory.mktemp("raw") / "corpus", quiet=True, sound=False)  # turns given
    cfg = compose([f"corpus.root={root}", f"output={root.parent / 'store'}", "annotations.format=csv"], "preprocess")
    preprocess(cfg)
    return root / "slot00"


def make_run(folder: Path, fusion: str, head: str = "three_class", seed: int = 0) -> Path:
    """A run folder as train.py leaves it (config.yaml + weights.pt), with seeded random weights. `fusion`
    may name a composed model (xae, iae): its own 50×50 input."""
    if fusion in ("xae", "iae"):
        return untrained_run(folder, head=head, seed=seed, model=fusion)
    return untrained_run(folder, fusion, head, image_size=IMAGE_SIZE, seed=seed)


def estimate_cfg(run: Path, recording: Path, out: Path, *extra: str):
    return compose(
        [
            f"run={run}",
            f"video={recording / 'naovideo.avi'}",
            f"out={out}",
            f"utterances={recording / 'utterances.csv'}",
            f"pose.dir={recording / 'openpose'}",
            "progress=false",
            *extra,
        ],
        "estimate",
    )


def offline_table(run: Path, store: Path) -> pd.DataFrame:
    """The offline test of the run's weights on the store's unflipped sequences: the module's test step
    (evaluation transform, then the whole network) on whole sequences."""
    model = load_network(run)
    store = SequenceStore(store)
    rows = np.flatnonzero(~store.sequences["flipped"].to_numpy())
    faces, poses = store.take(rows)
    transform = model.eval_transform()
    with torch.inference_mode():
        log_probs = model(*transform(torch.from_numpy(np.asarray(faces)), torch.from_numpy(np.asarray(poses))))
    table = store.sequences.iloc[rows][["utterance", "position", "addressee"]].reset_index(drop=True)
    table = table.rename(columns={"addressee": "label"})
    probs = log_probs.exp().numpy()
    for i, name in enumerate(model.classes):
        table[f"prob_{name}"] = probs[:, i]
    table["prediction"] = np.asarray(model.classes)[probs.argmax(axis=1)]
    table["slot"] = "slot00"
    return table


@pytest.fixture(scope="module")
def pose_run(tmp_path_factory) -> Path:
    return make_run(tmp_path_factory.mktemp("runs") / "pose", "pose")


# ------------------------------------------------------------------------------ streaming = offline


def assert_offline_equality(run: Path, recording: Path, out: Path) -> None:
    """Every unflipped sequence of the store preprocessing made, estimated live with the same
    probabilities (1e-5) and prediction; every utterance fully estimated live gets the offline vote."""
    streamed = pd.read_csv(out / "estimates.csv", keep_default_na=False)
    offline = offline_table(run, recording.parents[1] / "store")
    classes = load_network(run).classes
    estimated = streamed[streamed["reason"] == ""]
    both = offline.merge(estimated, on=["utterance", "position"], suffixes=("", "_stream"), validate="1:1")
    assert len(both) == len(offline) > 20  # every offline sequence was estimated live
    for name in classes:
        assert np.abs(both[f"prob_{name}"] - both[f"prob_{name}_stream"].astype(float)).max() <= 1e-5
    assert (both["prediction"] == both["prediction_stream"]).all()
    # the running vote after an utterance's last window is the offline utterance vote (method §8)
    complete = [
        u for u, g in streamed.groupby("utterance") if (g["reason"] == "").all() and u in set(offline.utterance)
    ]
    offline["label"] = offline["label"].where(offline["label"].isin(classes), classes[0])  # vote needs a label
    votes = vote(offline[offline["utterance"].isin(complete)], classes)
    final = streamed.groupby("utterance")["utterance_prediction"].last()
    assert len(votes) == len(complete) > 5
    utterances = votes.index.get_level_values("utterance")
    assert list(final.loc[utterances]) == list(votes["prediction"])


@pytest.mark.slow
@pytest.mark.parametrize("fusion", ["intermediate", "pose", "xae"])  # late fusion: the end-to-end test below
def test_streaming_equals_the_offline_test(recording, tmp_path, fusion):
    run = make_run(tmp_path / "run", fusion)
    estimate(estimate_cfg(run, recording, tmp_path / "out", "annotate=false"))
    assert_offline_equality(run, recording, tmp_path / "out")


@pytest.mark.slow
def test_estimates_csv_mp4_and_summary(recording, tmp_path):
    """The command end to end: method §13's columns, one video frame per input frame, a summary with scores."""
    run = make_run(tmp_path / "run", "late")
    out = tmp_path / "out"
    estimate(estimate_cfg(run, recording, out))
    assert_offline_equality(run, recording, out)
    table = pd.read_csv(out / "estimates.csv", keep_default_na=False)
    assert list(table.columns) == estimate_columns(("ROBOT", "LEFT", "RIGHT"))
    assert (table["window_end_ms"] - table["window_start_ms"] <= 800).all()
    assert (table["time_ms"] >= table["window_end_ms"] - 80).all()  # out at the window's end, not long after
    video = cv2.VideoCapture(str(recording / "naovideo.avi"))
    annotated = cv2.VideoCapture(str(out / "annotated.mp4"))
    n = int(video.get(cv2.CAP_PROP_FRAME_COUNT))
    assert int(annotated.get(cv2.CAP_PROP_FRAME_COUNT)) == n
    frames = 0
    while annotated.read()[0]:
        frames += 1
    assert frames == n
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames"] == n and summary["real_time_factor"] > 0
    assert summary["stream"]["windows"] == len(table)
    work, encode = summary["per_frame_ms"], summary["stage_ms"]["encode"]
    assert work["n"] == n and 0 < work["p50"] <= work["p95"] <= work["max"]
    assert encode["n"] > 0 and encode["p50"] <= encode["p95"] <= encode["max"]
    assert summary["faults"] == []  # a recording played whole: no fault
    offline = offline_table(run, recording.parents[1] / "store")
    offline = offline[offline["label"].isin(("ROBOT", "LEFT", "RIGHT"))]
    expected = score(offline, ("ROBOT", "LEFT", "RIGHT"))
    for key in ("test/sequence/f1_weighted", "test/utterance/f1_weighted", "test/first/f1_weighted"):
        assert summary["scores_as_offline"][key] == pytest.approx(expected[key], abs=1e-6)
    assert not list(tmp_path.glob(".out.tmp-*"))


@pytest.mark.slow
def test_a_csv_without_addressees_is_estimated_but_not_scored(recording, tmp_path, pose_run):
    csv = tmp_path / "who.csv"
    pd.read_csv(recording / "utterances.csv").drop(columns="addressee").to_csv(csv, index=False)
    cfg = estimate_cfg(pose_run, recording, tmp_path / "out", "annotate=false", f"utterances={csv}")
    summary = estimate(cfg)
    assert summary["scores"] is None and summary["stream"]["estimates"] > 20


# ------------------------------------------------------------------------------------- the timing


def stream_recording(estimator: StreamingEstimator, recording: Path, fps_factor: int) -> list:
    """The recording fed at its own 12.5 fps (`fps_factor` 1) or at 25 fps (2): each original frame is
    shown at its time + 40 ms, and a decoy — a black frame with nobody in it — at its own time, where no
    grid sample ever looks. A wrong resampling picks up decoys and loses windows."""
    video = cv2.VideoCapture(str(recording / "naovideo.avi"))
    poses = index_openpose(recording / "openpose")
    turns, _ = read_turns(recording / "utterances.csv", {"person1": "left", "person2": "right"})
    events = sorted([(t.start_ms, 1, t.speaker) for t in turns] + [(t.end_ms, 0, None) for t in turns])
    out, e, k = [], 0, 0
    while True:
        ok, image = video.read()
        if not ok:
            break
        people = read_openpose_json(poses[k], 640, 480)
        frames = [(80.0 * k, image, people)]
        if fps_factor == 2:
            frames = [(80.0 * k, np.zeros_like(image), []), (80.0 * k + 40, image, people)]
        for t, img, ppl in frames:
            while e < len(events) and events[e][0] <= t:
                when, is_start, speaker = events[e]
                out += estimator.speech(speaker, when, split=bool(is_start))
                e += 1
            out += estimator.push(img, t, ppl)
        k += 1
    return out + estimator.close()


@pytest.mark.slow
def test_the_same_windows_at_25_and_at_12_5_fps(recording, pose_run):
    slow = stream_recording(StreamingEstimator.from_run(pose_run), recording, 1)
    fast = stream_recording(StreamingEstimator.from_run(pose_run), recording, 2)
    key = [(e.utterance, e.position, e.window_start_ms, e.window_end_ms, e.prediction, e.reason) for e in slow]
    assert key == [(e.utterance, e.position, e.window_start_ms, e.window_end_ms, e.prediction, e.reason) for e in fast]
    assert len(slow) > 20
    for a, b in zip(slow, fast, strict=True):
        assert a.probs == pytest.approx(b.probs, abs=1e-6, nan_ok=True)


def feed(estimator, times, people_at, speech=None, image=None):
    """Push frames at `times`; `speech`: {time: speaker or None}; returns every estimate."""
    image = np.full((96, 128, 3), 90, np.uint8) if image is None else image
    out = []
    for t in times:
        if speech and t in speech:
            out += estimator.speech(speech[t], t)
        out += estimator.push(image, t, people_at(t))
    return out


@pytest.mark.slow
def test_a_face_lost_mid_utterance_loses_only_its_window(pose_run):
    times = [80.0 * k for k in range(35)]
    lost = {80.0 * 14}  # in the second window (frames 10–19 of the utterance, which starts at 0)

    def people_at(t):
        return two_people(nose=(t not in lost, True))

    out = feed(StreamingEstimator.from_run(pose_run), times, people_at, {0.0: "left"})
    assert [e.reason for e in out] == ["", "missing face", ""]
    assert out[1].prediction == "" and np.isnan(out[1].probs["ROBOT"])
    assert out[2].utterance_prediction != "" and out[1].utterance_prediction == out[0].utterance_prediction
    bridged = StreamingEstimator.from_run(pose_run, bridge=1)
    out = feed(bridged, times, people_at, {0.0: "left"})
    assert [e.reason for e in out] == ["", "", ""] and bridged.stats["bridged"] == 1


@pytest.mark.slow
def test_speaker_switch_pause_and_sliding_windows(pose_run):
    people = two_people()
    times = [80.0 * k for k in range(60)]
    # left speaks 0–1200 ms (15 frames: a window and a final overlapping one), right from 1200 ms
    out = feed(StreamingEstimator.from_run(pose_run), times, lambda t: people, {0.0: "left", 1200.0: "right"})
    left = [e for e in out if e.speaker == "left"]
    assert [(e.position, e.window_start_ms, e.window_end_ms) for e in left] == [(0, 0, 800), (1, 400, 1200)]
    assert {e.utterance for e in left} == {0} and {e.utterance for e in out if e.speaker == "right"} == {1}
    # silence ends an utterance once it lasts 80 ms (method §3.1): 0–400 ms is 5 frames, one padded window
    ended = feed(StreamingEstimator.from_run(pose_run), times, lambda t: people, {0.0: "left", 400.0: None})
    assert [(e.window_start_ms, e.window_end_ms) for e in ended] == [(0, 400)]
    est = StreamingEstimator.from_run(pose_run)
    est.speech("left", 0.0)
    for t in times[:30]:
        est.push(np.full((96, 128, 3), 90, np.uint8), t, people)
        if t == 400.0:
            est.speech(None, 430.0)
            est.speech("left", 470.0)  # 40 ms of silence: the same utterance
        if t == 1600.0:
            est.speech(None, 1610.0)
            est.speech("left", 1690.0)  # 80 ms: a new one
    est.close()
    assert est.stats["utterances"] == 2
    # a sliding window: an estimate every 2 frames over the last 10
    sliding = feed(StreamingEstimator.from_run(pose_run, hop=2), times[:20], lambda t: people, {0.0: "left"})
    assert [e.window_end_ms for e in sliding] == [800, 960, 1120, 1280, 1440]


def test_a_speaker_named_late_has_the_frames_since_speech_encoded_in_one_pass(tmp_path, monkeypatch):
    """A speaker named 640 ms after the speech began (a speech tracker's decision, backdated): the frames
    kept since then are encoded in one pass of the encoder, with the estimates of encoding them one by one."""
    import addressee.serving.stream as stream_module

    run = make_run(tmp_path / "run", "intermediate")
    rng = np.random.default_rng(0)
    images = {80.0 * k: rng.integers(0, 256, (96, 128, 3), dtype=np.uint8) for k in range(16)}

    def stream() -> tuple[list, list[int]]:
        est = StreamingEstimator.from_run(run)
        est.keep_frames(1000.0)
        passes: list[int] = []
        real = est.stages.encode_many
        est.stages.encode_many = lambda faces, poses: passes.append(len(faces)) or real(faces, poses)
        out = []
        for t, image in images.items():
            out += est.push(image, t, two_people())
            if t == 640.0:
                out += est.speech("left", 0.0, backdate=True)
        return out + est.close(), passes

    together, passes = stream()
    assert passes[0] == 8 and set(passes[1:]) == {1}  # 0–600 ms at once (grid 40, 120, …, 600), then one a frame
    monkeypatch.setattr(stream_module, "unencoded", lambda *args: [])
    alone, single = stream()
    assert set(single) == {1} and sum(single) == sum(passes)
    assert [e.window_end_ms for e in together] == [e.window_end_ms for e in alone] and len(together) == 2
    for a, b in zip(together, alone, strict=True):
        assert a.prediction == b.prediction and all(abs(a.probs[c] - b.probs[c]) <= 1e-5 for c in a.probs)


@pytest.mark.slow
def test_a_two_hour_stream_keeps_memory_flat(pose_run):
    """A camera at 5 fps for two hours (36,000 frames, each shown at two or three 80 ms grid times),
    someone speaking a third of the time."""

    def rss_mb() -> float:
        return psutil.Process().memory_info().rss / 2**20

    est = StreamingEstimator.from_run(pose_run)
    image, people = np.full((96, 128, 3), 90, np.uint8), two_people()
    n = 2 * 3600 * 5
    for k in range(n):
        t = 200.0 * k
        if k % 60 == 0:
            est.speech(("left", None, None, "right", None, None)[(k // 60) % 6], t)
        est.push(image, t, people)
        if k == n // 4:
            before = rss_mb()
        assert len(est.frames) <= 2 and len(est.utterances) <= 2
    assert est.stats["frames"] == n and est.stats["estimates"] == est.stats["windows"] > 2800
    assert rss_mb() - before < 8.0


# ----------------------------------------------------------------------------- the model and bad input


@pytest.mark.slow
def test_the_split_network_is_the_network():
    for fusion in ("intermediate", "late", "face", "pose"):
        torch.manual_seed(1)
        net = build_model(fusion, "binary", image_size=IMAGE_SIZE).eval()
        encoder, temporal = split_network(net)
        faces = torch.randint(0, 256, (3, 10, 50, 50, 3), dtype=torch.uint8)
        poses = torch.randn(3, 10, 18, 3)
        with torch.inference_mode():
            whole = net(*InputTransform(IMAGE_SIZE, faces=net.face_encoder is not None).eval()(faces, poses))
            parts = temporal(encoder(faces.flatten(0, 1), poses.flatten(0, 1)).view(3, 10, -1))
        assert torch.allclose(whole, parts, atol=1e-5)


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        ("empty video", "is not a readable video"),
        ("no model", "is not a run folder"),
        ("not a training run", "is not a trained run: it has no weights.pt"),
        ("weights of another fusion", "does not fit the intermediate fusion"),
        ("20 keypoints", "a person has 20 keypoints"),
        ("times outside the video", "start after the video's end"),
        ("both speaker and CSV", "give at most one"),
        ("someone else's folder", "is not an earlier output of this command"),
    ],
)
def test_bad_input_is_one_line_and_leaves_no_output(recording, tmp_path, pose_run, damage, message):
    run, video, csv, poses = pose_run, recording / "naovideo.avi", recording / "utterances.csv", recording / "openpose"
    out, extra = tmp_path / "out", []
    if damage == "empty video":
        video = tmp_path / "empty.avi"
        video.write_bytes(b"")
    elif damage == "no model":
        run = tmp_path / "nowhere"
    elif damage == "not a training run":
        run = tmp_path / "half"
        run.mkdir()
        shutil.copy(pose_run / "config.yaml", run)
    elif damage == "weights of another fusion":
        run = make_run(tmp_path / "other", "intermediate")
        shutil.copy(pose_run / "weights.pt", run / "weights.pt")
    elif damage == "20 keypoints":
        poses = tmp_path / "openpose"
        shutil.copytree(recording / "openpose", poses)
        first = sorted(poses.iterdir())[30]
        document = json.loads(first.read_text())
        document["people"][0]["pose_keypoints_2d"] += [0.0] * 6  # 20 keypoints
        first.write_text(json.dumps(document))
    elif damage == "times outside the video":
        csv = tmp_path / "late.csv"
        table = pd.read_csv(recording / "utterances.csv")
        table[["start_ms", "end_ms"]] *= 1000  # seconds taken for milliseconds
        table.to_csv(csv, index=False)
    elif damage == "both speaker and CSV":
        extra = ["speaker=left"]
    elif damage == "someone else's folder":
        out.mkdir()
        (out / "mine.txt").write_text("x")
    cfg = compose(
        [f"run={run}", f"video={video}", f"out={out}", f"utterances={csv}", f"pose.dir={poses}", "progress=false"]
        + extra,
        "estimate",
    )
    with pytest.raises(AddresseeError, match=message):
        estimate(cfg)
    left = sorted(p.name for p in tmp_path.iterdir() if p.name in ("out",) or p.name.startswith(".out"))
    assert left == (["out"] if damage == "someone else's folder" else [])


@pytest.mark.slow
def test_cli_help_and_exit_code(recording, tmp_path, pose_run):
    help_text = run_python("-m", "addressee.estimate", "--help", check=True).stdout
    for key in ("run:", "video:", "out:", "utterances:", "speaker:", "pose:", "hop:", "bridge:"):
        assert key in help_text
    done = run_python("-m", "addressee.estimate", f"run={pose_run}", f"video={tmp_path / 'none.avi'}",
                      f"out={tmp_path / 'out'}", "speaker=left", "pose.source=mediapipe")  # fmt: skip
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [f"error: {tmp_path / 'none.avi'}: video file is missing"]
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_with_mediapipe_the_worker_and_the_estimator_pose_with_graphs_of_their_own(
    recording, pose_run, tmp_path, monkeypatch
):
    """pipeline=true, pose.source=mediapipe: the worker that poses ahead and the estimator (a frame the
    worker did not pose) have MediaPipe graphs of their own, each called from one thread, so each tracks
    its frames in order, not in the order the two threads happen to reach them; both are closed at the
    end."""
    from addressee.perception.vision import mediapipe

    made = []

    class Graphs:  # stands in for MediaPipePose: which threads call each one
        def __init__(self, **settings):
            self.threads, self.closed = set(), False
            made.append(self)

        def __call__(self, image, time_ms=None):
            self.threads.add(threading.current_thread().name)
            return two_people()

        def close(self):
            self.closed = True

    monkeypatch.setattr(mediapipe, "MediaPipePose", Graphs)
    summary = estimate(estimate_cfg(pose_run, recording, tmp_path / "out", "pose.source=mediapipe"))
    assert len(made) == 2 and all(graphs.closed for graphs in made)
    assert made[0].threads == {"decode-and-pose"} and made[1].threads <= {threading.main_thread().name}
    assert summary["pipeline"] == "repeatable"  # a file: the loop decides which frames the worker poses
    made.clear()
    free = estimate(estimate_cfg(pose_run, recording, tmp_path / "free", "pose.source=mediapipe", "repeatable=false"))
    assert free["pipeline"] == "the worker decides" and made[0].threads == {"decode-and-pose"}


def test_push_refuses_what_is_not_a_frame_or_a_pose(pose_run):
    est = StreamingEstimator.from_run(pose_run)
    with pytest.raises(AddresseeError, match="BGR uint8 array"):
        est.push(np.zeros((4, 4), np.uint8), 0.0, [])
    with pytest.raises(AddresseeError, match=r"COCO-18 keypoints \[18, 3\]"):
        est.push(np.zeros((4, 4, 3), np.uint8), 0.0, [np.zeros((25, 3))])
    with pytest.raises(AddresseeError, match="speaker"):
        est.speech("middle")
    est.push(np.zeros((4, 4, 3), np.uint8), 80.0, [])
    assert est.push(np.zeros((4, 4, 3), np.uint8), 40.0, []) == [] and est.stats["frames_out_of_order"] == 1


def test_people_none_runs_the_pose_source_only_on_sampled_frames(pose_run):
    """`push(image, t)` without people: the configured pose source finds them, once per frame the grid
    samples (a 25 fps stream: every other frame), never in silence."""
    calls = []

    def pose_source(image):
        calls.append(image.shape)
        return two_people()

    est = StreamingEstimator.from_run(pose_run, pose_source=pose_source)
    image = np.full((96, 128, 3), 90, np.uint8)
    for k in range(10):  # 0.4 s of silence
        est.push(image, 40.0 * k)
    assert calls == []
    est.speech("left")
    out = [e for k in range(10, 40) for e in est.push(image, 40.0 * k)]
    assert (
        len(out) == 1 and out[0].reason == "" and len(calls) == est.stats["samples"] == 15
    )  # grid 400, 480, …, 1520 ms
