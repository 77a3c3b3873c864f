"""Who speaks when, found from the recording itself (docs/speakers.md): voice activity says *when*, the
sound's direction and the people's mouths say *who*.

    push_audio(samples, time_ms) ─ voice activity ──── a stretch of speech starts / ends
                                 └ (≥ 2 channels) direction of arrival ─┐
    push_frame(image, time_ms, people) ─ the two people's bearings ─────┴ sound: the nearer person
                                       └ each person's mouth opening ─── sight: the mouth that moves more

A stretch's speaker is named `decide_ms` after voice activity confirmed it (its start stays the
stretch's own, padded start), from the evidence since that start: the direction over the stretch's
audio mapped onto the people's bearings in the image, and each person's mouth motion. With both cues
the more confident wins when they disagree. Without audio the mouth alone says when and who. With one
person in view throughout the stretch, that person speaks (`ALONE`) unless their mouth, measured
still, says someone out of view does. A named stretch is split where another person takes over
without a pause (`handover.py`).

One `SpeechTracker` serves a file (`python -m addressee.speakers`) and a live stream (fed beside the
streaming estimator, addressee/serving/replay.py): it is causal, so a recording found offline and
streamed give the same utterances.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from addressee.perception.audio.continuity import SoundClock
from addressee.perception.audio.direction import DirectionFinder
from addressee.perception.audio.track import RATE
from addressee.perception.audio.voice import BLOCK_MS, VoiceActivity, VoiceConfig
from addressee.perception.vision.frame import ALONE
from addressee.perception.vision.keypoints import order_people
from addressee.perception.vision.mouth_motion import MouthMotion
from addressee.perception.vision.mouth_opening import MouthOpening
from addressee.perception.who_speaks.bearings import bearings, side_of
from addressee.perception.who_speaks.cues import alone_in_view, fuse, lone_speaker, too_soon_to_call_still
from addressee.perception.who_speaks.found import FoundUtterance, SpeechEvent
from addressee.perception.who_speaks.handover import SOUND_EVERY_MS, HandOver
from addressee.perception.who_speaks.plan import Plan

#: How long the count of people in view is kept (ms): longer than any stretch's wait for its decision.
VIEW_KEEP_MS = 10_000.0

#: Slack on top of the latencies a late-named start adds up to (`SpeechTracker.lookback_ms`): the start is
#: backdated to the millisecond, and the frame on screen then must still be kept, a camera frame's
#: interval (33–200 ms) earlier at most.
LOOKBACK_SLACK_MS = 200.0


@dataclass
class _Stretch:
    utterance: FoundUtterance
    audio_from: float  # the first audio sample kept for its direction
    named: bool = False


class SpeechTracker:
    """Audio and frames in, `SpeechEvent`s out (see the module docstring). `width`: the image's width in
    pixels (for the bearings). `voice`, `direction`, `mouth`, `motion`: the parts (built from `settings`
    when not given; tests pass their own). Not thread-safe: push from one thread."""

    def __init__(self, settings: dict, plan: Plan, width: int, rate: int = RATE, parts: dict | None = None):
        parts = dict(parts or {})
        self.settings, self.plan, self.width, self.rate = settings, plan, int(width), int(rate)
        self.decide_ms = float(settings["decide_ms"])
        self.split_turns = bool(settings["split_turns"])
        self.voice = parts.get("voice")
        if self.voice is None and plan.voice:
            self.voice = VoiceActivity(VoiceConfig(**settings["voice"]))
        self.direction = parts.get("direction")
        if self.direction is None and plan.sound:
            d = settings["direction"]
            assert plan.microphones is not None  # plan_cues gives sound an array
            self.direction = DirectionFinder(
                plan.microphones, rate, d["method"], int(d["nfft"]), (float(d["freq_low"]), float(d["freq_high"]))
            )
        self.mouth, self.motion = parts.get("mouth"), parts.get("motion")
        if plan.sight and (self.mouth is None or self.motion is None):
            threshold = settings["mouth"].get("threshold")
            self.mouth = self.mouth or MouthOpening(backend=plan.mouth_backend)
            self.motion = self.motion or MouthMotion(threshold=threshold, backend=plan.mouth_backend)
        # audio kept for directions: from the open stretch's start (or the last second when none is open)
        self.audio: deque[tuple[float, np.ndarray]] = deque()
        self.audio_ms = 0.0  # the stream time the audio has reached
        self.bearings: dict[str, float] = {}
        self.open: _Stretch | None = None
        self.found: list[FoundUtterance] = []
        self.seconds = {"voice": 0.0, "direction": 0.0, "mouth": 0.0}
        self.counts = {"voice": 0, "direction": 0, "mouth": 0}
        self.speaking_sight: str | None = None  # mouth-only mode: who is speaking now
        self.in_view: deque[tuple[float, int]] = deque()  # (frame time, people in it: 0, 1 or 2 for two or more)
        window = self.motion.window_ms if self.motion is not None else 800.0
        self.handover = HandOver(self.decide_ms, window)
        self.recent_sound: tuple[float, tuple[str | None, float]] = (-np.inf, (None, 0.0))  # (when, answer)
        self.clock = SoundClock(self.rate)  # where the sound is; its faults (`faults`)
        for note in plan.notes:
            self.clock.fault("microphones", 0.0, float("inf"), note)
        self.started_ms: float | None = None  # the first frame's time

    def lookback_ms(self) -> float:
        """How far back a speaker named now may start: what the estimator must keep of its frames. With
        voice activity: the speech heard before voice activity confirms a stretch, its padding on both
        sides, the `decide_ms` waited after, and two blocks of sound (`BLOCK_MS`, the blocks a recording
        is replayed in) for the decisions, which fall on a block's end; with the mouths alone, the window
        their motion is scored over. `LOOKBACK_SLACK_MS` on top of either."""
        if not self.plan.voice:
            assert self.motion is not None  # the mouths alone: the plan has sight
            return float(self.motion.window_ms) + LOOKBACK_SLACK_MS
        voice = self.settings["voice"]
        heard = float(voice["min_speech_ms"]) + 2 * float(voice["pad_ms"]) + self.decide_ms
        return heard + 2 * BLOCK_MS + LOOKBACK_SLACK_MS

    # ------------------------------------------------------------------------------------ inputs
    def push_audio(self, samples: np.ndarray, time_ms: float) -> list[SpeechEvent]:
        """Audio [channels, n] (or [n] mono) at `rate`, its first sample at stream time `time_ms`."""
        samples = np.asarray(samples, dtype=np.float32)
        if samples.ndim == 1:
            samples = samples[None]
        if self.voice is None:
            return []
        heard_to = self.clock.end_ms
        samples, time_ms, restart = self.clock.follow_on(samples, float(time_ms))  # late, overlapping, gaps
        out: list[SpeechEvent] = []
        if restart:  # a long gap: the speech before it ends where the sound stopped
            assert heard_to is not None  # a restart follows sound heard
            out += self._flush(heard_to)
            self.audio.clear()
        if not samples.shape[1]:
            return out
        self.audio.append((float(time_ms), samples))
        self.audio_ms = float(time_ms) + 1000.0 * samples.shape[1] / self.rate
        start = time.perf_counter()
        events = self.voice.push(samples.mean(axis=0), float(time_ms))
        self.seconds["voice"] += time.perf_counter() - start
        self.counts["voice"] += 1
        out += self._voiced(events)
        out += self._maybe_decide(self.audio_ms)
        self._forget_audio()
        return out

    def wants_frame(self) -> bool:
        """Whether the next frame's people (and mouths) are needed: while speech may be going on (the voice
        detector's candidate is open, or a stretch is), or always when the mouths alone find speech."""
        if not self.plan.voice:
            return self.plan.sight
        return self.open is not None or (self.voice is not None and bool(self.voice.active))

    def push_frame(self, image: np.ndarray | None, time_ms: float, people: list[np.ndarray]) -> list[SpeechEvent]:
        """A camera frame and its people's COCO-18 poses in pixels: their bearings, and their mouths."""
        ordered = order_people(people)
        self.bearings = bearings(people, self.width, self.plan.hfov_deg) or self.bearings  # the last seen
        self.in_view.append((float(time_ms), len(ordered)))
        self.started_ms = float(time_ms) if self.started_ms is None else self.started_ms
        if self.plan.voice:
            self.clock.frame(float(time_ms), self.started_ms)  # no sound at all: one line, once
        while self.in_view and self.in_view[0][0] < float(time_ms) - VIEW_KEEP_MS:
            self.in_view.popleft()
        out: list[SpeechEvent] = []
        if self.plan.sight and image is not None and ordered and self.wants_frame():
            assert self.mouth is not None and self.motion is not None
            start = time.perf_counter()
            sides = ("left", "right") if len(ordered) >= 2 else (ALONE,)
            for side, pose in zip(sides, ordered, strict=True):
                opening = self.mouth(image, pose, side)  # one Face Mesh tracker per side
                self.motion.push(side, float(time_ms), np.nan if opening is None else float(opening))
            self.seconds["mouth"] += time.perf_counter() - start
            self.counts["mouth"] += 1
            if not self.plan.voice:
                out += self._sight_alone(float(time_ms), sides)
        if self.plan.voice:
            out += self._maybe_decide(self.audio_ms)  # decisions follow the audio's clock
            out += self._maybe_hand_over(float(time_ms))
        return out

    @property
    def faults(self) -> list[dict]:
        """The sound's faults (late, gaps, none at all), each logged once when found (continuity.py)."""
        return self.clock.faults

    def close(self, time_ms: float) -> list[SpeechEvent]:
        """The stream ended at `time_ms`: an open stretch ends there."""
        self.clock.close(time_ms)
        return self._flush(time_ms)

    def _flush(self, time_ms: float) -> list[SpeechEvent]:
        """The sound stopped at `time_ms` (the stream's end, or a long gap): voice activity's stream and
        an open stretch end there."""
        out = self._voiced(self.voice.flush(float(time_ms))) if self.voice is not None else []
        if self.open is not None:
            out += self._close(float(time_ms), float(time_ms))
        return out

    # ------------------------------------------------------------------------------------ decisions
    def _voiced(self, events) -> list[SpeechEvent]:
        """Voice activity's starts and ends: stretches opened and closed."""
        out: list[SpeechEvent] = []
        for event in events:
            opens = event.kind == "start"
            out += self._open(event.time_ms, event.known_ms) if opens else self._close(event.time_ms, event.known_ms)
        return out

    def _open(self, start_ms: float, known_ms: float) -> list[SpeechEvent]:
        out = self._close(start_ms, known_ms) if self.open is not None else []
        self.handover.reset()
        self.open = _Stretch(FoundUtterance(start_ms=start_ms, onset_known_ms=known_ms), audio_from=start_ms)
        return out

    def _close(self, end_ms: float, known_ms: float) -> list[SpeechEvent]:
        stretch, self.open = self.open, None
        if stretch is None:
            return []
        out = [] if stretch.named else self._decide(stretch, known_ms)
        u = stretch.utterance
        u.end_ms = max(end_ms, u.start_ms)
        self.found.append(u)
        if u.speaker is not None:
            out.append(SpeechEvent(None, u.end_ms, known_ms, u))
        return out

    def _maybe_decide(self, now_ms: float) -> list[SpeechEvent]:
        stretch = self.open
        if stretch is None or stretch.named or now_ms < stretch.utterance.onset_known_ms + self.decide_ms:
            return []
        u = stretch.utterance
        if alone_in_view(self.in_view, u.start_ms, now_ms) and too_soon_to_call_still(self.motion, u.start_ms, now_ms):
            return []  # asked again at the next block; a stretch that ends first is decided at its end
        return self._decide(stretch, now_ms)

    def _maybe_hand_over(self, now_ms: float) -> list[SpeechEvent]:
        """Turns that abut: the open, named stretch split where the cues over the last window have named
        another person for `decide_ms` (`handover.py`); the newcomer's stretch starts there, named."""
        stretch = self.open
        if not self.split_turns or stretch is None or not stretch.named or stretch.utterance.speaker in (None, ALONE):
            return []
        u = stretch.utterance
        window = self.handover.window_ms
        sight = self._by_sight(now_ms - window, now_ms) if self.plan.sight else (None, 0.0)
        # the direction costs ~20 ms: found again only without sight, or when the mouths name someone else
        asked = not self.plan.sight or sight[0] not in (None, u.speaker)
        if self.plan.sound and asked and now_ms - self.recent_sound[0] >= SOUND_EVERY_MS:
            self.recent_sound = (now_ms, self._by_sound(max(stretch.audio_from, now_ms - window)))
        sound = self.recent_sound[1] if self.plan.sound and asked else (None, 0.0)
        who, confidence, source = fuse(sound, sight)
        assert u.speaker is not None  # named, not alone: checked above
        changed = self.handover.update(u.speaker, (who, confidence), now_ms)
        if changed is None or who is None:
            return []
        split = min(max(changed, u.start_ms), now_ms)
        u.end_ms = split
        self.found.append(u)
        taken = FoundUtterance(start_ms=split, speaker=who, confidence=confidence, source=source, sound=sound,
                               sight=sight, onset_known_ms=now_ms, known_ms=now_ms, handed_over=True)  # fmt: skip
        self.open = _Stretch(taken, audio_from=split, named=True)
        return [SpeechEvent(who, split, now_ms, taken)]  # the newcomer's start ends the turn before

    def _decide(self, stretch: _Stretch, now_ms: float) -> list[SpeechEvent]:
        """Name the stretch's speaker from the evidence since its start."""
        stretch.named = True
        self.handover.reset()
        u = stretch.utterance
        u.known_ms = now_ms
        if alone_in_view(self.in_view, u.start_ms, now_ms):
            u.sight = lone_speaker(self.motion, u.start_ms, now_ms)
            u.speaker, u.confidence, u.source = u.sight[0], u.sight[1], "alone" if u.sight[0] else ""
            return [SpeechEvent(u.speaker, u.start_ms, now_ms, u)] if u.speaker is not None else []
        if self.plan.sound:
            u.sound = self._by_sound(stretch.audio_from)
        if self.plan.sight:
            u.sight = self._by_sight(u.start_ms, now_ms)
        u.speaker, u.confidence, u.source = fuse(u.sound, u.sight)
        return [SpeechEvent(u.speaker, u.start_ms, now_ms, u)] if u.speaker is not None else []

    def _by_sound(self, from_ms: float) -> tuple[str | None, float]:
        chunks = [(t, a) for t, a in self.audio if t + 1000.0 * a.shape[1] / self.rate > from_ms]
        if not chunks or len(self.bearings) < 2:
            return None, 0.0
        samples = np.concatenate([a for _, a in chunks], axis=1)
        skip = max(0, int(round((from_ms - chunks[0][0]) * self.rate / 1000.0)))
        samples = samples[:, skip:]
        assert self.direction is not None  # the plan has sound: built in __init__
        if samples.shape[1] < self.direction.nfft * 2:
            return None, 0.0
        start = time.perf_counter()
        azimuth, strength = self.direction.azimuth(samples)
        self.seconds["direction"] += time.perf_counter() - start
        self.counts["direction"] += 1
        side, margin = side_of(azimuth, self.bearings)
        if side is None:
            return None, 0.0
        # strength 0.25 is a clear direction in a reverberant room (0.45 anechoic; noise under 0.05)
        clear = min(1.0, max(0.0, (float(strength) - 0.05) / 0.20))
        return side, clear * (1.0 - math.exp(-float(margin) / 10.0))

    def _by_sight(self, start_ms: float, end_ms: float) -> tuple[str | None, float]:
        assert self.motion is not None
        scores = {side: self.motion.score(side, start_ms, end_ms)[0] for side in ("left", "right")}
        valid = {s: v for s, v in scores.items() if v is not None and np.isfinite(v)}
        if not valid:
            return None, 0.0
        best = max(valid, key=lambda s: valid[s])
        other = valid.get("right" if best == "left" else "left", 0.0)
        total = valid[best] + other
        return best, float((valid[best] - other) / total) if total > 0 else 0.0

    def _sight_alone(self, time_ms: float, sides: tuple[str, ...]) -> list[SpeechEvent]:
        """No audio: the mouths say when and who (each side's running speaking state; `sides`: the two
        people's, or the one person's in view)."""
        assert self.motion is not None
        speaking = [side for side in sides if self.motion.speaking(side, time_ms)]
        who = speaking[0] if len(speaking) == 1 else None
        if self.speaking_sight in speaking:
            who = self.speaking_sight  # the one speaking goes on while their mouth moves
        elif len(speaking) == 2:  # both mouths move: the one moving clearly more, else nobody yet
            scores = {s: self.motion.score(s, time_ms - self.motion.window_ms, time_ms)[0] for s in speaking}
            best, other = sorted(speaking, key=lambda s: -scores[s])
            who = best if scores[best] > 1.5 * scores[other] else None
        out: list[SpeechEvent] = []
        if who == self.speaking_sight:
            return out
        if self.open is not None:  # ended, like it started, half a window back
            u = self.open.utterance
            u.end_ms = max(u.start_ms, time_ms - self.motion.window_ms / 2.0)
            self.found.append(u)
            out.append(SpeechEvent(None, u.end_ms, time_ms, u))
            self.open = None
        if who is not None:
            # dated half a window back, as mouth.segments does: the score's window is centred there
            start = max(time_ms - self.motion.window_ms / 2.0, self.started_ms or 0.0)  # not before the first frame
            start = max(start, self.found[-1].end_ms or 0.0) if self.found else start
            u = FoundUtterance(start_ms=start, speaker=who, onset_known_ms=time_ms, known_ms=time_ms)
            by = lone_speaker(self.motion, start, time_ms) if who == ALONE else self._by_sight(start, time_ms)
            u.sight = (who, by[1])
            u.confidence, u.source = u.sight[1], "sight"
            self.open = _Stretch(u, start, named=True)
            out.append(SpeechEvent(who, start, time_ms, u))
        self.speaking_sight = who
        return out

    def _forget_audio(self) -> None:
        keep_from = self.open.audio_from if self.open is not None else self.audio_ms - 1000.0
        while self.audio and self.audio[0][0] + 1000.0 * self.audio[0][1].shape[1] / self.rate < keep_from:
            self.audio.popleft()

    def timings_ms(self) -> dict[str, float]:
        """Mean ms per voice-activity push, per direction and per frame's mouths."""
        return {k: 1000.0 * self.seconds[k] / self.counts[k] if self.counts[k] else float("nan") for k in self.seconds}
