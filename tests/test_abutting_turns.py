"""Turns that abut (docs/speakers.md#turns-that-abut): one stretch of voice, two speakers one after the
other without a pause; the stretch is split where the speaker changed, the newcomer named, and the
speaker time (the share of speech credited to the right person) scores it."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from helpers import two_people
from test_one_in_view import BLOCK, FRAME_MS, WIDTH, loud_frame, settings

from addressee.evaluation.speech_scores import speaker_time
from addressee.perception.audio.voice import VoiceActivity, VoiceConfig
from addressee.perception.vision.mouth_motion import MouthMotion
from addressee.perception.who_speaks.handover import HandOver
from addressee.perception.who_speaks.plan import Plan
from addressee.perception.who_speaks.tracker import SpeechTracker
from addressee.serving import StreamingEstimator
from addressee.serving.replay import Feed

VOICE = (400.0, 5200.0)  # one stretch of voice
CHANGE = 2800.0  # the left person talks before it, the right one from it


def mouths(t: float, side: str, change: float = CHANGE) -> float:
    talking = (side == "left") == (t < change)
    return 0.05 + (0.04 if talking else 0.0005) * np.sin(t / 60.0)


def tracker(change: float = CHANGE) -> SpeechTracker:
    s = settings()
    plan = Plan(voice=True, sound=False, sight=True, microphones=None, hfov_deg=60.97, mouth_backend="pixels")
    state = {"t": 0.0}
    parts = {
        "voice": VoiceActivity(VoiceConfig(**s["voice"]), model=loud_frame),
        "mouth": lambda image, pose, side: mouths(state["t"], side, change),
        "motion": MouthMotion(backend="pixels"),
    }
    t = SpeechTracker(s, plan, WIDTH, parts=parts)
    t.script_time = state  # the scripted mouths read the feed's time
    return t


def feed(track: SpeechTracker, until_ms: float = 6000.0, estimator=None) -> list:
    image, out = np.full((96, WIDTH, 3), 90, np.uint8), []
    play = Feed(estimator, track) if estimator is not None else None
    for k in range(int(until_ms / FRAME_MS)):
        t = k * FRAME_MS
        track.script_time["t"] = t
        sound = np.full(BLOCK, 0.2 if VOICE[0] <= t < VOICE[1] else 0.0, np.float32)
        if play is None:
            track.push_frame(image, t, two_people())
            track.push_audio(sound, t)
        else:
            out += play.frame(image, t, two_people())
            out += play.sound(sound, t)
    if play is None:
        track.close(until_ms)
    else:
        out += play.end(until_ms)
    return out


def test_a_turn_taken_without_a_pause_is_split_where_the_speaker_changed():
    track = tracker()
    feed(track)
    found = track.found
    assert [u.speaker for u in found] == ["left", "right"]
    first, second = found
    assert first.end_ms == second.start_ms and abs(second.start_ms - CHANGE) <= 400
    assert second.handed_over and not first.handed_over and second.source == "sight"
    assert second.known_ms - CHANGE < 1000  # found within a second of the change
    truth = [("left", VOICE[0], CHANGE), ("right", CHANGE, VOICE[1])]
    scored = speaker_time(truth, [(u.speaker, u.start_ms, u.end_ms) for u in found])
    unsplit = speaker_time(truth, [("left", found[0].start_ms, found[-1].end_ms)])
    assert scored["credited"] >= 0.85 > unsplit["credited"]
    assert scored["credited"] + scored["misattributed"] + scored["unnamed"] == pytest.approx(1.0)


def test_one_speaker_throughout_is_not_split():
    track = tracker(change=1e9)  # the left person talks the whole stretch
    feed(track)
    assert [u.speaker for u in track.found] == ["left"] and not track.found[0].handed_over


def test_the_estimator_follows_the_split(tmp_path):
    from addressee.models.loading import untrained_run

    run = untrained_run(tmp_path / "run", "pose", "three_class", image_size=26, seed=0)
    estimates = feed(tracker(), estimator=StreamingEstimator.from_run(run))
    speakers = [e.speaker for e in estimates]
    assert "left" in speakers and "right" in speakers and speakers.index("right") > speakers.index("left")
    first_right = next(e for e in estimates if e.speaker == "right")
    assert abs(first_right.window_start_ms - CHANGE) <= 400  # the newcomer's windows start at the change


def test_a_challenge_must_hold_to_take_over():
    handover = HandOver(hold_ms=160.0, window_ms=800.0)
    assert handover.update("left", ("right", 0.9), 1000.0) is None  # first seen
    assert handover.update("left", ("right", 0.1), 1080.0) is None  # too unsure: the challenge ends
    assert handover.update("left", ("right", 0.9), 1160.0) is None
    assert handover.update("left", ("right", 0.9), 1240.0) is None  # 80 ms held
    assert handover.update("left", ("right", 0.9), 1320.0) == 1160.0 - 400.0  # 160 ms: dated half a window back
    assert handover.update("left", ("left", 0.9), 1400.0) is None  # the current speaker: no challenge


@pytest.mark.slow
def test_on_a_synthetic_recording_with_turns_that_abut_splitting_credits_more_speech(tmp_path):
    """A synthetic slot where every change of speaker comes without a pause: the stretches are split
    where the speaker changed, and more of the speech is credited to the right person than unsplit."""
    from test_speakers import speakers_cfg

    from addressee.data.synthetic import SyntheticConfig
    from addressee.data.synthetic.raw import write_raw_corpus
    from addressee.speakers import find_speakers

    config = SyntheticConfig(seed=0, scale=0.3, n_slots=1, abutting=1.0)
    slot = write_raw_corpus(config, tmp_path / "corpus", quiet=True) / "slot00"
    table = pd.read_csv(slot / "utterances.csv")
    changes = (table["speaker"].to_numpy()[1:] != table["speaker"].to_numpy()[:-1]).sum()
    abutting = (table["start_ms"].to_numpy()[1:] == table["end_ms"].to_numpy()[:-1]).sum()
    assert abutting == changes > 0  # the generator's option: every change without a pause
    labels = f"labels={slot / 'utterances.csv'}"
    split = find_speakers(speakers_cfg(slot, tmp_path / "split.csv", labels))
    whole = find_speakers(speakers_cfg(slot, tmp_path / "whole.csv", labels, "speech.split_turns=false"))
    assert split["handed_over"] > 0 == whole["handed_over"]
    assert split["stretches"] > whole["stretches"]
    gained = split["scores"]["speaker_time"]["credited"] - whole["scores"]["speaker_time"]["credited"]
    assert gained > 0.05 and split["scores"]["speaker_time"]["credited"] > 0.8
