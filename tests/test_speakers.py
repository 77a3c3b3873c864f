"""Who speaks, found: the scores' definitions, the cues' fusion and planning, the streaming estimator's
late-named starts, and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from addressee.config import compose
from addressee.errors import AddresseeError
from addressee.evaluation.speech import attribution, boundary_errors, detection_error, match
from addressee.models.loading import untrained_run
from addressee.perception.speakers import FoundUtterance, SpeechEvent, fuse, plan_cues
from addressee.schemas import check
from addressee.serving import StreamingEstimator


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


def two_people() -> list[np.ndarray]:
    people = []
    for centre in (30, 90):
        pose = np.zeros((18, 3), np.float32)
        pose[:, 0] = centre + np.linspace(-8, 8, 18)
        pose[:, 1] = np.linspace(30, 90, 18)
        pose[:, 2] = 0.9
        pose[0] = (centre, 18, 0.9)
        pose[1] = (centre, 32, 0.9)
        people.append(pose)
    return people


@pytest.fixture(scope="module")
def pose_run(tmp_path_factory):
    return untrained_run(tmp_path_factory.mktemp("runs") / "pose", "pose", "three_class", image_size=64, seed=0)


def test_a_speaker_named_late_starts_where_the_speech_did(pose_run):
    """Named at 400 ms for speech from 80 ms: the utterance starts at 80 ms, its windows on that grid, the
    same estimates as when told at 80 ms."""
    image, people = np.full((96, 128, 3), 90, np.uint8), two_people()
    late = StreamingEstimator.from_run(pose_run, speech_tracker=ScriptedTracker("left", 80.0, 400.0, 1680.0))
    told = StreamingEstimator.from_run(pose_run)
    out_late, out_told = [], []
    for k in range(30):
        t = 80.0 * k
        if t == 80.0:
            out_told += told.speech("left", 80.0)
        if t == 1680.0:
            out_told += told.speech(None, 1680.0)
        out_late += late.push(image, t, people)
        out_told += told.push(image, t, people)
    out_late += late.close()
    out_told += told.close()
    assert [(e.window_start_ms, e.window_end_ms) for e in out_late] == [(80, 880), (880, 1680)]
    assert [e.row() for e in out_late] != [] and len(out_late) == len(out_told)
    for a, b in zip(out_late, out_told, strict=True):
        assert a.window_start_ms == b.window_start_ms and a.prediction == b.prediction
        assert a.probs == pytest.approx(b.probs)
    assert late.speech_events[0].known_ms - late.speech_events[0].time_ms == 320.0
    assert len(late.frames) <= 12  # frames kept: the lookback (800 ms), not the whole stream


def test_push_audio_without_a_tracker_is_refused(pose_run):
    with pytest.raises(AddresseeError, match="push_audio: needs a speech tracker"):
        StreamingEstimator.from_run(pose_run).push_audio(np.zeros(160, np.float32), 0.0)
