"""Faults of a live stream (docs/serving.md#faults): each keeps the loop running, is logged in one line,
and is listed with the windows it touched."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from helpers import two_people
from test_one_in_view import settings

from addressee.errors import AddresseeError
from addressee.models.loading import untrained_run
from addressee.perception.audio.continuity import SoundClock
from addressee.perception.audio.track import RATE
from addressee.perception.audio.voice import VoiceActivity, VoiceConfig
from addressee.perception.who_speaks.plan import Plan, plan_cues
from addressee.perception.who_speaks.tracker import SpeechTracker
from addressee.serving import StreamingEstimator
from addressee.serving.faults import STALL_MS, summarise

IMAGE = np.full((96, 128, 3), 90, np.uint8)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return untrained_run(tmp_path_factory.mktemp("runs") / "pose", "pose", "three_class", image_size=26, seed=0)


def stream(run, times, people_at=lambda t: two_people()):
    estimator = StreamingEstimator.from_run(run)
    out = estimator.speech("left", 0.0)
    for t in times:
        out += estimator.push(IMAGE, t, people_at(t))
    out += estimator.close()
    return estimator, out


def test_a_camera_that_stalls_is_one_line_and_its_windows_are_listed(run, caplog):
    times = [80.0 * k for k in range(10)] + [80.0 * k for k in range(25, 40)]  # nothing from 800 to 2000 ms
    with caplog.at_level(logging.WARNING, logger="addressee.serving"):
        estimator, estimates = stream(run, times)
    faults = summarise(estimator.faults, [], estimates)
    assert [(f["kind"], f["from_ms"], f["to_ms"]) for f in faults] == [("camera stall", 720.0, 2000.0)]
    touched = {(e.utterance, e.position) for e in estimates if e.window_start_ms < 2000 and e.window_end_ms > 720}
    assert {tuple(w) for w in faults[0]["windows"]} == touched and touched
    said = "camera stall at 720 ms: no frame for 1280 ms: the windows there hold the last one"
    assert [r.message for r in caplog.records] == [said]
    assert len(estimates) == 4  # the loop went on: every window of the 3.2 s utterance
    assert 1280 > STALL_MS


def test_a_person_leaving_mid_utterance_is_one_line_until_they_are_back(run, caplog):
    def people(t):
        return two_people()[:1] if 960 <= t < 1600 else two_people()  # the right-hand person steps out

    with caplog.at_level(logging.WARNING, logger="addressee.serving"):
        estimator, estimates = stream(run, [80.0 * k for k in range(40)], people)
    faults = summarise(estimator.faults, [], estimates)
    assert [(f["kind"], f["from_ms"], f["to_ms"]) for f in faults] == [("out of view", 1000.0, 1640.0)]
    lost = {(e.utterance, e.position) for e in estimates if e.reason}
    assert lost and lost <= {tuple(w) for w in faults[0]["windows"]}
    assert len(caplog.records) == 1 and "someone left the view" in caplog.records[0].message
    assert any(not e.reason and e.window_start_ms >= 1640 for e in estimates)  # estimates again once back


def test_sound_that_comes_late_leaves_gaps_or_stops_is_heard_as_one_stream(caplog):
    clock, block = SoundClock(RATE), np.ones((1, 1536), np.float32)  # 96 ms blocks
    with caplog.at_level(logging.WARNING, logger="addressee.speech"):
        assert clock.follow_on(block, 0.0)[1:] == (0.0, False)
        samples, at, restart = clock.follow_on(block, 50.0)  # late: 46 ms of it already heard
        assert (samples.shape[1], at, restart) == (1536 - 736, 96.0, False)
        samples, at, restart = clock.follow_on(block, 400.0)  # 254 ms of nothing: silence in front
        assert (samples.shape[1], at, restart, samples[0, :10].sum()) == (1536 + 4064, 146.0, False, 0.0)
        assert clock.follow_on(block, 3000.0)[1:] == (3000.0, True)  # over a second: a new stream
        clock.frame(4000.0, 0.0)
        clock.frame(5200.0, 0.0)  # no sound for over 2 s: once
        clock.follow_on(block, 5300.0)
    kinds = [(f["kind"], f["from_ms"], f["to_ms"]) for f in clock.faults]
    assert kinds == [("late sound", 50.0, 96.0), ("sound gap", 146.0, 400.0), ("sound gap", 496.0, 3000.0),
                     ("no sound", 3096.0, 5300.0)]  # fmt: skip
    assert len(caplog.records) == 4


def test_a_long_gap_ends_the_speech_before_it_and_the_tracker_goes_on():
    s = settings()
    plan = Plan(voice=True, sound=False, sight=False, microphones=None, hfov_deg=60.97)
    model = lambda frame: 0.9 if float(np.abs(frame).mean()) > 0.05 else 0.0  # noqa: E731
    tracker = SpeechTracker(s, plan, 128, parts={"voice": VoiceActivity(VoiceConfig(**s["voice"]), model=model)})
    loud = np.full(1536, 0.2, np.float32)
    for k in range(20):  # speech from 0 to 1.92 s
        tracker.push_audio(loud, 96.0 * k)
    for k in range(60, 80):  # the sound comes back at 5.76 s: still speech
        tracker.push_audio(loud, 96.0 * k)
    tracker.close(8000.0)
    spans = [(round(u.start_ms), round(u.end_ms)) for u in tracker.found]
    assert len(spans) == 2 and spans[0][1] <= 1920 + 100 and spans[1][0] >= 5760 - 100
    assert [f["kind"] for f in tracker.faults] == ["sound gap"]


def test_a_live_microphone_without_the_channels_named_runs_without_a_direction():
    s = settings()
    s["direction"]["microphones"] = "nao"
    plan = plan_cues(s, 2, {}, "mic:0")
    assert (plan.voice, plan.sound, plan.sight) == (True, False, True)
    assert plan.notes == ("mic:0 gives 2 channel(s), the geometry 'nao' has 4: no direction",)
    tracker = SpeechTracker(s, plan, 128)
    assert [f["kind"] for f in tracker.faults] == ["microphones"]
    with pytest.raises(AddresseeError, match="clip.avi: has 2 audio channel"):  # a recording: refused, as before
        plan_cues(s, 2, {}, "clip.avi")


def test_someone_joining_a_lone_speaker_is_a_fault_of_its_own(run):
    estimator = StreamingEstimator.from_run(run)
    out = estimator.speech("alone", 0.0)
    for k in range(40):
        t = 80.0 * k
        out += estimator.push(IMAGE, t, two_people() if 960 <= t < 1600 else two_people()[:1])
    out += estimator.close()
    faults = summarise(estimator.faults, [], out)
    assert [(f["kind"], f["from_ms"], f["to_ms"]) for f in faults] == [("not alone", 1000.0, 1640.0)]
    assert {e.reason for e in out} == {"", "not alone"}


def test_a_person_flickering_in_and_out_is_logged_once_an_utterance_and_kept_every_time(run, caplog):
    def people(t):
        return two_people()[:1] if int(t // 400) % 2 else two_people()  # gone every other 400 ms

    with caplog.at_level(logging.WARNING, logger="addressee.serving"):
        estimator, estimates = stream(run, [80.0 * k for k in range(40)], people)
    faults = summarise(estimator.faults, [], estimates)
    assert len(faults) >= 3 and {f["kind"] for f in faults} == {"out of view"}
    assert len(caplog.records) == 1
