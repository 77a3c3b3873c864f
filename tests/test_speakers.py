"""Who speaks, found: the scores' definitions, the cues' fusion and planning, the streaming estimator's
late-named starts, and bad input."""

from __future__ import annotations

import json
import math
import shutil
import threading
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers import two_people
from scipy.io import wavfile

from addressee import grid
from addressee.config import compose
from addressee.data.sequences import sequence_frames
from addressee.data.store import SequenceStore
from addressee.data.synthetic import SyntheticConfig
from addressee.data.synthetic.raw import write_raw_corpus
from addressee.errors import AddresseeError
from addressee.evaluation.speech_scores import attribution, boundary_errors, detection_error, match
from addressee.models.loading import untrained_run
from addressee.perception.vision.frame import MISSING_FACE, MISSING_POSE
from addressee.perception.who_speaks.found import COLUMNS, FoundUtterance, SpeechEvent
from addressee.perception.who_speaks.plan import plan_cues
from addressee.perception.who_speaks.tracker import fuse
from addressee.preprocess.pipeline import preprocess
from addressee.schemas import check
from addressee.serving import StreamingEstimator
from addressee.serving.cli import estimate
from addressee.serving.found_speech import UNMATCHED
from addressee.serving.recording import Ahead, read_turns
from addressee.serving.replay import Feed, open_audio
from addressee.speakers import find_speakers


def settings(**changes) -> dict:
    cfg = compose([f"speech.{k}={v}" for k, v in changes.items()] + ["run=x", "video=x", "out=x"], "estimate")
    from omegaconf import OmegaConf

    return OmegaConf.to_container(cfg.speech, resolve=True)


# ------------------------------------------------------------------------------------------ scores


def test_detection_error_is_false_alarm_plus_miss_over_speech():
    reference = [(1000.0, 2000.0), (3000.0, 4000.0)]
    found = [(1100.0, 2000.0), (2500.0, 2700.0), (3000.0, 4000.0)]
    d = detection_error(reference, found)
    assert d["speech_ms"] == 2000 and d["missed_ms"] == 100 and d["false_alarm_ms"] == 200
    assert d["detection_error_rate"] == pytest.approx(0.15)
    assert detection_error(reference, reference)["detection_error_rate"] == 0.0
    assert math.isnan(detection_error([], found)["detection_error_rate"])


def test_boundaries_match_the_most_overlapping_stretch():
    reference = [(1000.0, 2000.0), (3000.0, 4000.0), (6000.0, 6500.0)]
    found = [(900.0, 1500.0), (1500.0, 2100.0), (3040.0, 3980.0)]
    assert match(reference, found) == [0, 2, None]  # 0 overlaps 500 ms, 1 overlaps 500 ms: the first wins
    b = boundary_errors(reference, found)
    assert b["matched"] == pytest.approx(2 / 3)
    assert b["onset_mean_ms"] == pytest.approx((-100 + 40) / 2)
    assert b["offset_median_abs_ms"] == pytest.approx((500 + 20) / 2)


def test_attribution_counts_only_what_the_cue_named():
    reference = [("left", 0.0, 1000.0), ("right", 2000.0, 3000.0), ("left", 4000.0, 5000.0), ("right", 7000, 8000)]
    found = [(0.0, 900.0), (2100.0, 3000.0), (4000.0, 5000.0)]
    a = attribution(reference, found, ["left", "left", None])
    assert (a.named, a.correct) == (2, 1) and a.accuracy == 0.5 and a.coverage == pytest.approx(2 / 3)


# ------------------------------------------------------------------------------------------ fusion


def test_fusion_agreeing_disagreeing_and_single_cues():
    assert fuse(("left", 0.6), ("left", 0.5)) == ("left", pytest.approx(0.8), "sound+sight")
    assert fuse(("left", 0.6), ("right", 0.2)) == ("left", pytest.approx(0.4), "sound")
    assert fuse(("left", 0.1), ("right", 0.7)) == ("right", pytest.approx(0.6), "sight")
    assert fuse((None, 0.0), ("right", 0.3)) == ("right", 0.3, "sight")
    assert fuse((None, 0.0), (None, 0.0)) == (None, 0.0, "")


def test_cues_planned_from_the_audio_and_refused_when_impossible():
    auto = settings()
    assert plan_cues(auto, 0, {}, "v.avi").source == "sight"  # no audio: the mouths alone
    mono = plan_cues(auto, 1, {}, "v.avi")
    assert mono.voice and mono.source == "sight"  # one channel: voice says when, mouths who
    assert plan_cues(auto, 4, {"microphones": "nao"}, "v.avi").source == "sound+sight"
    stereo = plan_cues(settings(**{"direction.microphones": "stereo"}), 2, {}, "v.avi")
    assert stereo.microphones.name == "stereo" and stereo.hfov_deg == pytest.approx(60.97)
    with pytest.raises(AddresseeError, match="v.avi: has a mono audio track: speech.cues=sound needs two"):
        plan_cues(settings(cues="sound"), 1, {"microphones": "nao"}, "v.avi")
    with pytest.raises(AddresseeError, match="v.avi: has no audio track, and speech.cues=both"):
        plan_cues(settings(cues="both"), 0, {}, "v.avi")
    with pytest.raises(AddresseeError, match="v.avi: has 2 audio channel.s. but the microphone geometry 'nao' has 4"):
        plan_cues(settings(cues="sound"), 2, {"microphones": "nao"}, "v.avi")
    with pytest.raises(AddresseeError, match="speech.direction.microphones: is not set"):
        plan_cues(settings(cues="sound"), 2, {}, "v.avi")
    with pytest.raises(AddresseeError, match="speech.direction.microphones: is 'ring'; expected a preset"):
        plan_cues(settings(cues="sound", **{"direction.microphones": "ring"}), 2, {}, "v.avi")


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("speech.voice.offset=0.7", "speech.voice.offset: is 0.7: the offset threshold must be above 0 and below"),
        ("speech.cues=ears", "speech.cues: is 'ears'; expected"),
        ("speech.direction.nfft=500", "speech.direction.nfft: is 500; expected a power of two"),
        ("speech.direction.microphones=[[0,0,0]]", "speech.direction.microphones: must be a microphone preset"),
        ("labels=a.csv", None),
    ],
)
def test_the_speech_config_is_checked(override, message):
    cfg = compose(["run=r", "video=v.avi", "out=o", "pose.dir=p", override], "estimate")
    if message is None:
        check("estimate", cfg)  # labels= scores found speech
        with pytest.raises(AddresseeError, match="labels: scores found speech"):
            check(
                "estimate",
                compose(["run=r", "video=v.avi", "out=o", "pose.dir=p", override, "speaker=left"], "estimate"),
            )
        return
    with pytest.raises(AddresseeError, match=message):
        check("estimate", cfg)


# ------------------------------------------------------------------------------------------ the stream


class ScriptedTracker:
    """A speech tracker that names `speaker` at `known_ms` for speech that began at `start_ms`."""

    def __init__(self, speaker, start_ms, known_ms, end_ms):
        self.script = [(known_ms, speaker, start_ms), (end_ms, None, end_ms)]
        self.frames = 0

    def lookback_ms(self) -> float:
        return 800.0

    def wants_frame(self) -> bool:
        return True

    def push_audio(self, samples, time_ms):
        return self._due(time_ms)

    def push_frame(self, image, time_ms, people):
        self.frames += 1
        return self._due(time_ms)

    def close(self, time_ms):
        return self._due(math.inf)

    def _due(self, now):
        out = []
        while self.script and self.script[0][0] <= now:
            known, speaker, at = self.script.pop(0)
            out.append(SpeechEvent(speaker, at, known, FoundUtterance(at)))
        return out


@pytest.fixture(scope="module")
def pose_run(tmp_path_factory):
    return untrained_run(tmp_path_factory.mktemp("runs") / "pose", "pose", "three_class", image_size=64, seed=0)


def test_a_speaker_named_late_starts_where_the_speech_did(pose_run):
    """Named at 400 ms for speech from 80 ms: the utterance starts at 80 ms, its windows on that grid, the
    same estimates as when told at 80 ms."""
    image, people = np.full((96, 128, 3), 90, np.uint8), two_people()
    late = StreamingEstimator.from_run(pose_run)
    feed = Feed(late, ScriptedTracker("left", 80.0, 400.0, 1680.0))
    told = StreamingEstimator.from_run(pose_run)
    out_late, out_told = [], []
    for k in range(30):
        t = 80.0 * k
        if t == 80.0:
            out_told += told.speech("left", 80.0)
        if t == 1680.0:
            out_told += told.speech(None, 1680.0)
        out_late += feed.frame(image, t, people)
        out_told += told.push(image, t, people)
    out_late += feed.end(30 * 80.0)
    out_told += told.close()
    assert [(e.window_start_ms, e.window_end_ms) for e in out_late] == [(80, 880), (880, 1680)]
    assert [e.row() for e in out_late] != [] and len(out_late) == len(out_told)
    for a, b in zip(out_late, out_told, strict=True):
        assert a.window_start_ms == b.window_start_ms and a.prediction == b.prediction
        assert a.probs == pytest.approx(b.probs)
    assert late.speech_events[0].known_ms - late.speech_events[0].time_ms == 320.0
    assert len(late.frames) <= 12  # frames kept: the lookback (800 ms), not the whole stream


def test_sound_without_a_tracker_is_refused(pose_run):
    """The estimator never hears the sound: a feed without a speech tracker refuses it in one line."""
    with pytest.raises(AddresseeError, match="sound: needs a speech tracker"):
        Feed(StreamingEstimator.from_run(pose_run)).sound(np.zeros(160, np.float32), 0.0)
    assert not hasattr(StreamingEstimator, "push_audio")


# ------------------------------------------------------------------------------------------ end to end

RAW = SyntheticConfig(seed=0, scale=0.15, n_slots=1)


@pytest.fixture(scope="module")
def recordings(tmp_path_factory) -> dict[str, Path]:
    """One synthetic slot with its sound track, and the same slot without one."""
    root = tmp_path_factory.mktemp("speech")
    return {
        "sound": write_raw_corpus(RAW, root / "sound", quiet=True) / "slot00",
        "silent": write_raw_corpus(RAW, root / "silent", quiet=True, sound=False) / "slot00",
    }


def speakers_cfg(slot: Path, out: Path, *extra: str):
    return compose(
        [f"video={slot / 'naovideo.avi'}", f"out={out}", f"pose.dir={slot / 'openpose'}", "progress=false", *extra],
        "speakers",
    )


@pytest.mark.slow
def test_who_speaks_is_found_from_sound_and_sight(recordings, tmp_path):
    slot = recordings["sound"]
    out = tmp_path / "found.csv"
    summary = find_speakers(speakers_cfg(slot, out, f"labels={slot / 'utterances.csv'}"))
    assert summary["cues"] == "sound+sight" and summary["microphones"] == "nao"  # from recording.json
    scores = summary["scores"]
    assert scores["matched"] == 1.0 and scores["detection_error_rate"] < 0.3
    assert scores["onset_median_abs_ms"] < 80
    attribution = scores["attribution"]
    assert attribution["sound"]["accuracy"] >= 0.8 and attribution["both"]["accuracy"] >= 0.9
    assert attribution["sight"]["accuracy"] >= 0.7
    found = pd.read_csv(out)
    assert list(found.columns) == [*COLUMNS[:3], "addressee", *COLUMNS[3:]]  # with labels=: their addressees
    assert set(found["speaker"]) == {"left", "right"}
    turns, _ = read_turns(out, {})  # the CSV estimate reads
    assert len(turns) == len(found) == summary["named"]
    # and preprocessing: the found timing with the annotated addressees, into a store
    shutil.copy(out, slot / "found.csv")
    cfg = compose(
        [f"corpus.root={slot.parent}", f"output={tmp_path / 'store'}", "annotations.format=csv",
         "annotations.csv=found.csv", "+speakers.left=left", "+speakers.right=right"],
        "preprocess",
    )  # fmt: skip
    dropped = preprocess(cfg)["total"]["dropped"]
    # the store is the found CSV cut as preprocessing cuts any annotation: each row with a matched addressee
    # an utterance (numbered in time order) sampled every 80 ms from its start and cut into the §3.7
    # sequences of its length; an UNMATCHED row an unknown label; no other drop but a frame's missing face
    rows = found[found["addressee"] != UNMATCHED].sort_values(["start_ms", "speaker"]).reset_index(drop=True)
    frames = SequenceStore(tmp_path / "store").slots[0].frames
    kept = frames[~frames["flipped"]]
    assert dropped["unknown label"] == int((found["addressee"] == UNMATCHED).sum())
    assert dropped["too short"] == dropped["outside the video"] == dropped[MISSING_POSE] == 0
    assert kept["utterance"].nunique() + dropped[MISSING_FACE] == len(rows) > 0
    for utterance, stored in kept.groupby("utterance"):
        row = rows.iloc[utterance]
        times = grid.sample_times(int(row.start_ms), grid.n_frames(row.start_ms, row.end_ms))
        chunks = sequence_frames(len(times))
        assert stored["time_ms"].tolist() == np.concatenate([times[c] for c in chunks]).tolist()
        assert stored["sequence"].nunique() == len(chunks)
        assert set(stored["addressee"]) == {row.addressee} and set(stored["speaker"]) == {f"slot00-{row.speaker}"}
    assert json.loads(out.with_suffix(".json").read_text())["scores"]["utterances"] == scores["utterances"]


@pytest.mark.slow
def test_estimate_finds_speech_inline_as_the_speakers_command_does(recordings, tmp_path, pose_run):
    """The same causal tracker: the utterances estimate streams are those python -m addressee.speakers
    writes; scored on the annotation's addressees."""
    slot = recordings["sound"]
    find_speakers(speakers_cfg(slot, tmp_path / "found.csv"))
    cfg = compose(
        [f"run={pose_run}", f"video={slot / 'naovideo.avi'}", f"out={tmp_path / 'est'}",
         f"pose.dir={slot / 'openpose'}", f"labels={slot / 'utterances.csv'}", "progress=false", "annotate=false"],
        "estimate",
    )  # fmt: skip
    summary = estimate(cfg)
    inline = pd.read_csv(tmp_path / "est" / "utterances.csv")
    offline = pd.read_csv(tmp_path / "found.csv")
    pd.testing.assert_frame_equal(inline, offline)
    assert summary["who_speaks"] == "found" and summary["stream"]["utterances"] == len(offline)
    assert summary["scores"] is not None and summary["speech"]["scores"]["annotated_utterances_streamed"] > 0
    latency = summary["speech"]["latency_ms"]
    assert 250 < latency["voice_confirmed"]["median"] < latency["speaker_named"]["median"] < 1000
    assert 700 < latency["first_estimate"]["median"] < 1100  # a window's 800 ms, not the decision's delay on top


@pytest.mark.slow
def test_without_audio_the_mouths_alone_find_who_speaks(recordings, tmp_path):
    slot = recordings["silent"]
    summary = find_speakers(speakers_cfg(slot, tmp_path / "found.csv", f"labels={slot / 'utterances.csv'}"))
    assert summary["cues"] == "sight" and not summary["voice_activity"]
    scores = summary["scores"]
    assert scores["matched"] >= 0.8 and scores["attribution"]["sight"]["accuracy"] >= 0.8
    assert scores["detection_error_rate"] < 0.6  # the mouths' 800 ms window blurs when, not who


@pytest.mark.slow
@pytest.mark.parametrize(
    ("case", "message"),
    [
        ("no audio, sound asked", "naovideo.avi: has no audio track, and speech.cues=sound finds the speaker by sound"),
        ("mono, direction asked", "mono.wav: has a mono audio track: speech.cues=sound needs two or more"),
        ("wrong geometry", "naovideo.avi: has 4 audio channel.s. but the microphone geometry 'stereo' has 2"),
        ("unreadable audio", "noise.wav: is not a readable audio or video file"),
    ],
)
def test_bad_audio_input_is_one_line_and_writes_nothing(recordings, tmp_path, pose_run, case, message):
    slot = recordings["silent" if case == "no audio, sound asked" else "sound"]
    extra = {
        "no audio, sound asked": ["speech.cues=sound"],
        "mono, direction asked": ["speech.cues=sound", f"speech.audio={tmp_path / 'mono.wav'}"],
        "wrong geometry": ["speech.direction.microphones=stereo"],
        "unreadable audio": [f"speech.audio={tmp_path / 'noise.wav'}"],
    }[case]
    wavfile.write(tmp_path / "mono.wav", 16000, np.zeros(16000, np.int16))
    (tmp_path / "noise.wav").write_bytes(b"RIFF" + bytes(range(256)) * 8)
    with pytest.raises(AddresseeError, match=message):
        find_speakers(speakers_cfg(slot, tmp_path / "found.csv", *extra))
    est = [f"run={pose_run}", f"video={slot / 'naovideo.avi'}", f"out={tmp_path / 'est'}"]
    with pytest.raises(AddresseeError, match=message):
        estimate(compose([*est, f"pose.dir={slot / 'openpose'}", "progress=false", *extra], "estimate"))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mono.wav", "noise.wav"]  # nothing half-written


def test_frames_decoded_and_posed_ahead_in_a_worker_thread():
    """`Ahead`: the same frames in order, posed one per 80 ms while wanted, a worker's error raised here."""
    frames = [(np.full((4, 4, 3), k, np.uint8), 40.0 * k, k) for k in range(12)]  # a 25 fps camera
    posed: list[int] = []

    def pose(image):
        posed.append(int(image[0, 0, 0]))
        return two_people()

    out = []
    for _image, _t, k, people in Ahead(frames, pose):  # by default, one frame per 80 ms grid step
        out.append((k, people is not None))
    assert [k for k, _ in out] == list(range(12))
    assert posed == [k for k, has in out if has] == [0, 2, 4, 6, 8, 10]
    posed.clear()
    asked, asked_on = [], set()

    def needed(time_ms):  # what the feed will use: asked in order, on the loop's thread
        asked.append(time_ms)
        asked_on.add(threading.current_thread().name)
        return time_ms in (40.0, 120.0, 160.0)

    assert [k for *_, k, people in Ahead(frames, pose, needed) if people is not None] == [1, 3, 4]
    assert posed == [1, 3, 4] and asked == [40.0 * k for k in range(12)]
    assert asked_on == {threading.main_thread().name}  # by default the loop decides (repeatable)
    posed.clear()
    asked.clear()
    asked_on.clear()
    assert [k for *_, k, people in Ahead(frames, pose, needed, lead=None) if people is not None] == [1, 3, 4]
    assert posed == [1, 3, 4] and asked == [40.0 * k for k in range(12)] and asked_on == {"decode-and-pose"}

    def broken(image):
        raise AddresseeError("pose", "the pose source failed")

    for lead in (2, None):
        with pytest.raises(AddresseeError, match="pose: the pose source failed"):
            list(Ahead(frames, broken, lead=lead))
    with pytest.raises(ValueError, match="lead must be at least 1 frame, not 0"):
        Ahead(frames, pose, lead=0)


def test_a_microphone_without_portaudio_is_one_line(monkeypatch):
    """Live audio needs PortAudio; where sounddevice cannot load it, `mic:<index>` is refused in one line."""
    import builtins

    real_import = builtins.__import__

    def no_portaudio(name, *args, **kwargs):
        if name == "sounddevice":
            raise OSError("PortAudio library not found")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_portaudio)
    with pytest.raises(AddresseeError, match=r"^mic:0: cannot be opened: PortAudio library not found \(install"):
        open_audio({"audio": "mic:0"}, 0)
    with pytest.raises(AddresseeError, match="speech.audio: is 'mic:x'; a microphone is mic:<device index>"):
        open_audio({"audio": "mic:x"}, 0)


def test_a_reader_that_stops_early_does_not_hang_the_worker():
    frames = [(np.zeros((4, 4, 3), np.uint8), 80.0 * k, k) for k in range(50)]
    for lead in (2, None):
        ahead = Ahead(frames, None, lead=lead, depth=1)
        for _image, _t, k, _people in ahead:
            if k == 2:
                break  # the worker holds a full queue, or waits for the loop; stopping must still end it
        assert not ahead.thread.is_alive()
