"""One person in view (docs/speakers.md#one-person-in-view): with voice active, the one person the camera
sees is the speaker (`alone`) unless their mouth, measured still, says someone out of view speaks; their
frames reach the model as the speaker's."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import two_people

from addressee.config import compose
from addressee.models.loading import untrained_run
from addressee.perception.audio.track import RATE
from addressee.perception.audio.voice import VoiceActivity, VoiceConfig
from addressee.perception.vision.frame import ALONE, MISSING_POSE, NOT_ALONE, SIDES, speaker_frame
from addressee.perception.vision.mouth_motion import MouthMotion
from addressee.perception.who_speaks.cues import ALONE_UNSEEN_CONFIDENCE
from addressee.perception.who_speaks.plan import Plan
from addressee.perception.who_speaks.tracker import SpeechTracker
from addressee.serving import StreamingEstimator

WIDTH, FRAME_MS, BLOCK = 128, 80.0, int(RATE * 0.08)  # an 80 ms block of sound beside each frame
SPEECH = (400.0, 2800.0)  # the voice's stretch (ms)


def settings() -> dict:
    from omegaconf import OmegaConf

    cfg = compose(["run=x", "video=x", "out=x"], "estimate")
    return OmegaConf.to_container(cfg.speech, resolve=True)


def loud_frame(frame: np.ndarray) -> float:
    """A voice detector for the test's sound: speech wherever the samples are loud."""
    return 0.9 if float(np.abs(frame).mean()) > 0.05 else 0.0


class ScriptedMouth:
    """Mouth openings by side and time: `moving` sides talk (an opening that swings), others hold theirs;
    `unseen` sides have no mouth found."""

    def __init__(self, moving=(), unseen=()):
        self.moving, self.unseen, self.t = set(moving), set(unseen), 0.0

    def __call__(self, image, pose, side):
        if side in self.unseen:
            return None
        if side in self.moving:
            return 0.05 + 0.04 * np.sin(self.t / 60.0)
        return 0.05 + 0.0005 * np.sin(self.t / 60.0)  # a still mouth's jitter


def track(people_at, mouth: ScriptedMouth, voice: bool = True, until_ms: float = 3600.0) -> SpeechTracker:
    """A tracker (voice, and the mouths by the pixels measure's threshold) fed a frame and 80 ms of sound
    every 80 ms; `people_at(t)` gives the people in the frame at t."""
    s = settings()
    plan = Plan(voice=voice, sound=False, sight=True, microphones=None, hfov_deg=60.97, mouth_backend="pixels")
    parts = {"mouth": mouth, "motion": MouthMotion(backend="pixels")}
    if voice:
        parts["voice"] = VoiceActivity(VoiceConfig(**s["voice"]), model=loud_frame)
    tracker = SpeechTracker(s, plan, WIDTH, parts=parts)
    image = np.full((96, WIDTH, 3), 90, np.uint8)
    for k in range(int(until_ms / FRAME_MS)):
        t = k * FRAME_MS
        mouth.t = t
        tracker.push_frame(image, t, people_at(t))
        loud = SPEECH[0] <= t < SPEECH[1]
        tracker.push_audio(np.full(BLOCK, 0.2 if loud else 0.0, np.float32), t)
    tracker.close(until_ms)
    return tracker


def one_person(t: float) -> list[np.ndarray]:
    return two_people()[1:]  # the right-hand one of the helper's two, alone in view


def test_the_one_person_in_view_is_named_when_their_mouth_moves():
    found = track(one_person, ScriptedMouth(moving={ALONE})).found
    assert len(found) == 1
    u = found[0]
    assert (u.speaker, u.source) == (ALONE, "alone")
    assert u.sight[0] == ALONE and 0.6 <= u.confidence <= 1.0
    assert u.start_ms < SPEECH[0] + 100 and u.end_ms > SPEECH[1] - 100


def test_a_still_mouth_says_someone_out_of_view_speaks():
    found = track(one_person, ScriptedMouth()).found
    assert len(found) == 1 and found[0].speaker is None  # the stretch is found, named for nobody


class PausingMouth(ScriptedMouth):
    """A talker whose mouth holds still for the stretch's first `still_ms` (a pause between syllables, or
    speech that starts on a held vowel), then moves."""

    def __init__(self, still_ms: float):
        super().__init__(moving={ALONE})
        self.still_ms = still_ms

    def __call__(self, image, pose, side):
        if self.t < SPEECH[0] + self.still_ms:
            return 0.05 + 0.0005 * np.sin(self.t / 60.0)
        return super().__call__(image, pose, side)


def test_a_mouth_still_for_less_than_a_window_does_not_yet_say_someone_else_speaks():
    """Still for the first 600 ms of the stretch (past the decision's usual moment), moving after: the
    still verdict waits for a window of the mouth, so the one in view is named (was: nobody, from the
    first four frames). A mouth still over the whole window still names nobody (the test above)."""
    found = track(one_person, PausingMouth(still_ms=600.0)).found
    assert len(found) == 1 and (found[0].speaker, found[0].source) == (ALONE, "alone")
    assert found[0].known_ms > SPEECH[0] + 600  # named once the mouth moved, not before


def test_a_mouth_not_found_leaves_the_one_in_view_as_the_speaker():
    u = track(one_person, ScriptedMouth(unseen={ALONE})).found[0]
    assert (u.speaker, u.confidence, u.source) == (ALONE, ALONE_UNSEEN_CONFIDENCE, "alone")


def test_two_people_in_view_are_told_apart_as_before():
    u = track(lambda t: two_people(), ScriptedMouth(moving={"left"})).found[0]
    assert (u.speaker, u.source) == ("left", "sight")


def test_a_second_person_in_the_stretch_is_not_alone():
    """One person, then two, while the stretch waits for its decision: the two-person rule decides."""
    u = track(lambda t: one_person(t) if t < 480 else two_people(), ScriptedMouth(moving={"right"})).found[0]
    assert u.speaker == "right" and u.source == "sight"


def test_without_sound_the_one_mouth_says_when_and_who():
    found = track(one_person, ScriptedMouth(moving={ALONE}), voice=False).found
    assert [u.speaker for u in found] == [ALONE] and found[0].source == "sight"
    assert found[0].start_ms == 0.0  # talking from the first frame: dated there, not half a window before it
    assert track(one_person, ScriptedMouth(), voice=False).found == []


def test_a_lone_speakers_frame_needs_exactly_one_person():
    image = np.full((96, WIDTH, 3), 90, np.uint8)
    alone = speaker_frame(image, one_person(0), SIDES[ALONE])
    assert alone.reason is None and alone.face is not None and alone.pose is not None
    assert speaker_frame(image, [], SIDES[ALONE]).reason == MISSING_POSE
    assert speaker_frame(image, two_people(), SIDES[ALONE]).reason == NOT_ALONE
    assert speaker_frame(image, one_person(0), SIDES["left"]).reason == MISSING_POSE  # the paper's rule stays


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return untrained_run(tmp_path_factory.mktemp("runs") / "face", "intermediate", "three_class", image_size=26, seed=0)


def test_a_lone_speaker_gets_the_estimates_of_the_same_person_seen_on_the_left(run):
    """Alone in view, the speaker's frames are the ones the model gets when the same person stands on the
    left of two: the same estimates."""
    image = np.full((96, WIDTH, 3), 90, np.uint8)
    left, right = two_people(x=(30, 110))
    estimates = {}
    for speaker, people in ((ALONE, [left]), ("left", [left, right])):
        estimator = StreamingEstimator.from_run(run)
        out = estimator.speech(speaker, 0.0)
        for k in range(25):
            out += estimator.push(image, k * FRAME_MS, people)
        estimates[speaker] = out + estimator.close()
    alone, told = estimates[ALONE], estimates["left"]
    assert len(alone) == len(told) >= 2 and all(e.reason == "" for e in alone)
    for a, b in zip(alone, told, strict=True):
        assert a.speaker == ALONE and a.prediction == b.prediction
        assert a.probs == pytest.approx(b.probs, abs=1e-6)
