"""What went wrong in a live stream, and which windows it touched (docs/serving.md#faults): a camera that
stalls or drops frames, sound that comes late or not at all, a microphone without the channels the config
names, a speaker who leaves the view mid-utterance. None of them stops the loop: each is logged in one
line when it happens (the `addressee.serving` logger; Hydra's apps print it) and kept for the summary,
which lists the windows each one touched.
"""

from __future__ import annotations

import logging
import math
from dataclasses import asdict, dataclass, field

from addressee.grid import FRAME_MS
from addressee.perception.vision.frame import MISSING_FACE, NOT_ALONE

log = logging.getLogger("addressee.serving")

#: No frame for longer than this (ms): the camera stalled or dropped frames. Three 80 ms grid steps: a
#: window then samples the last frame shown for at least two of its ten frames.
STALL_MS = 3 * FRAME_MS


@dataclass
class Fault:
    """One fault: its `kind`, when (`from_ms` to `to_ms`, stream time), what happened, and the windows
    (utterance, position) it touched, filled in by `summarise`."""

    kind: str
    from_ms: float
    to_ms: float
    what: str
    windows: list[tuple[int, int]] = field(default_factory=list)

    def row(self) -> dict:
        return {**asdict(self), "windows": [list(w) for w in self.windows]}


class Faults:
    """The faults of one stream, in the order they happened."""

    def __init__(self) -> None:
        self.found: list[Fault] = []
        self._seen: set[int] = set()  # utterances whose speaker was in view at least once
        self._out: dict[int, Fault] = {}  # utterance → its speaker's open "out of view"
        self._logged: set[tuple[int, str]] = set()  # (utterance, kind) already logged once

    def add(self, kind: str, from_ms: float, to_ms: float, what: str, logged: bool = True) -> Fault:
        """A fault, kept; logged in one line unless `logged` is False (a repeat the log already named)."""
        fault = Fault(kind, float(from_ms), float(to_ms), what)
        self.found.append(fault)
        if logged:
            log.warning("%s at %.0f ms: %s", kind, from_ms, what)
        return fault

    def camera(self, last_ms: float | None, time_ms: float) -> None:
        """A frame at `time_ms` after the last at `last_ms`: a stall when the gap is over `STALL_MS`."""
        if last_ms is not None and time_ms - last_ms > STALL_MS:
            gap = time_ms - last_ms
            self.add(
                "camera stall", last_ms, time_ms, f"no frame for {gap:.0f} ms: the windows there hold the last one"
            )

    def view(self, utterance: int, speaker: str, time_ms: float, lost: bool, reason: str) -> None:
        """A grid sample of `utterance`: its speaker (or the other person, whom who-is-who needs) gone from
        view after being seen opens an "out of view" fault, and someone joining a lone speaker a "not
        alone" one; once the speaker's frames are whole again, it ends there. A face not found in a pose
        that is there is neither."""
        fault = self._out.get(utterance)
        if not lost:
            self._seen.add(utterance)
            if fault is not None:
                fault.to_ms = float(time_ms)
                del self._out[utterance]
        elif reason != MISSING_FACE and fault is None and utterance in self._seen:
            joined = reason == NOT_ALONE  # a lone speaker joined by someone: whose face it is is not known
            kind, change = (
                ("not alone", "someone came into view") if joined else ("out of view", "someone left the view")
            )
            what = f"utterance {utterance} ({speaker}): {reason}, {change}; no estimate until that ends"
            # a person flickering in and out of detection: the utterance's first of each kind is logged,
            # the rest are kept for the summary
            first = (utterance, kind) not in self._logged
            self._logged.add((utterance, kind))
            self._out[utterance] = self.add(kind, time_ms, math.inf, what, logged=first)

    def close(self, end_ms: float) -> None:
        """The stream ended: what was still going on ends there."""
        for fault in self.found:
            fault.to_ms = min(fault.to_ms, float(end_ms))
        self._out.clear()


def summarise(stream: Faults, sound: list[dict], estimates) -> list[dict]:
    """Every fault of a stream (the estimator's `faults`, the speech tracker's `faults` of the sound), in
    time order, each with the windows of `estimates` (utterance, position) whose span overlaps its time:
    summary.json's `faults`."""
    every = sorted([*stream.found, *(Fault(**f) for f in sound)], key=lambda f: f.from_ms)
    for fault in every:
        fault.windows = [
            (e.utterance, e.position)
            for e in estimates
            if e.window_start_ms < fault.to_ms and e.window_end_ms > fault.from_ms
        ]
    return [fault.row() for fault in every]


def describe(faults: list[dict]) -> str:
    """One line for a printed summary: each kind of fault, how many, and the windows they touched."""
    kinds: dict[str, list[int]] = {}
    for f in faults:
        counts = kinds.setdefault(f["kind"], [0, 0])
        counts[0] += 1
        counts[1] += len(f["windows"])
    return "; ".join(f"{kind} {n} ({w} window(s))" for kind, (n, w) in kinds.items())
