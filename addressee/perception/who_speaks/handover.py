"""Turns that abut (docs/speakers.md#turns-that-abut): in conversation one person often takes over from
another without a pause, so one stretch of voice holds two turns. While a stretch is open and named,
the tracker asks the cues about the last `window_ms` alone; when they name another person, with at
least `min_confidence`, and keep naming them for `hold_ms`, the turn changed: `HandOver.update` says
when, and the tracker splits the stretch there.

The change is dated half a window before the evidence first named the newcomer: the recent window's
score turns when about half of it is the newcomer's speech.
"""

from __future__ import annotations

from dataclasses import dataclass

#: The least confidence of the recent evidence naming another person for it to count as a challenge.
HANDOVER_MIN_CONFIDENCE = 0.3
#: The sound's direction over the recent window is found again at most this often (ms): SRP-PHAT costs
#: about 20 ms a second of audio, and a turn lasts seconds.
SOUND_EVERY_MS = 320.0


@dataclass(frozen=True)
class Challenger:
    speaker: str
    since_ms: float  # when the recent evidence first named them


class HandOver:
    """The challenge to the current speaker of an open stretch, updated with each look at the recent
    evidence. `hold_ms`: how long the challenger must be named without a break (the tracker's
    `decide_ms`); `window_ms`: the recent evidence's length."""

    def __init__(self, hold_ms: float, window_ms: float, min_confidence: float = HANDOVER_MIN_CONFIDENCE):
        self.hold_ms, self.window_ms, self.min_confidence = float(hold_ms), float(window_ms), float(min_confidence)
        self.challenger: Challenger | None = None

    def reset(self) -> None:
        self.challenger = None

    def update(self, current: str, recent: tuple[str | None, float], now_ms: float) -> float | None:
        """`recent`: who the last window's evidence names and how sure, at `now_ms`. Returns the time the
        turn changed, once another person than `current` has been named for `hold_ms`; else None."""
        who, confidence = recent
        if who is None or who == current or confidence < self.min_confidence:
            self.challenger = None
            return None
        if self.challenger is None or self.challenger.speaker != who:
            self.challenger = Challenger(who, float(now_ms))
            return None
        if float(now_ms) - self.challenger.since_ms < self.hold_ms:
            return None
        changed = self.challenger.since_ms - self.window_ms / 2.0
        self.challenger = None
        return changed
