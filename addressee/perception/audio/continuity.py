"""Sound that does not follow on (docs/serving.md#faults): a live source's blocks may come late, overlap
the last one, leave a gap, or stop. Voice activity needs one unbroken stream, so each block is checked
against where the stream is before it is heard: a block that overlaps is cut to what is new, a short gap
is heard as silence, a long one ends the stream (and any speech in it) and starts a new one. Each is
logged in one line and kept (`faults`); so is a stretch of frames with no sound at all.
"""

from __future__ import annotations

import logging

import numpy as np

log = logging.getLogger("addressee.speech")

#: Blocks this close to where the stream is (ms) follow on: the voice detector's own tolerance (a 32 ms frame).
FOLLOW_ON_MS = 32.0
#: A gap up to this long (ms) is heard as silence; a longer one restarts the stream.
FILL_MS = 1000.0
#: Frames for this long (ms) with no sound: the sound stopped (or never came).
NO_SOUND_MS = 2000.0


class SoundClock:
    """Where a stream of sound is (`end_ms`: the end of the last block heard), and the faults found. `rate`:
    samples per second."""

    def __init__(self, rate: int):
        self.rate = int(rate)
        self.end_ms: float | None = None
        self.faults: list[dict] = []
        self.silent_since: float | None = None  # an open "no sound" fault's start

    def fault(self, kind: str, from_ms: float, to_ms: float, what: str) -> None:
        self.faults.append({"kind": kind, "from_ms": float(from_ms), "to_ms": float(to_ms), "what": what})
        log.warning("%s at %.0f ms: %s", kind, from_ms, what)

    def follow_on(self, samples: np.ndarray, time_ms: float) -> tuple[np.ndarray, float, bool]:
        """A block [channels, n] whose first sample is at `time_ms` → (the samples to hear, their time,
        whether the stream must restart first). Overlap: cut (nothing left: an empty block); a gap up to
        `FILL_MS`: silence in front; a longer one: restart."""
        reported = self.silent_since is not None  # a "no sound" fault covers the gap: it ends here
        if reported:
            self.faults[-1]["to_ms"] = float(time_ms)
            self.silent_since = None
        end, n = self.end_ms, samples.shape[-1]
        block_ms = 1000.0 * n / self.rate
        if end is None or abs(time_ms - end) <= FOLLOW_ON_MS:
            self.end_ms = (time_ms if end is None else end) + block_ms
            return samples, time_ms if end is None else end, False
        if time_ms < end:  # late: it overlaps what was heard
            skip = min(n, int(round((end - time_ms) * self.rate / 1000.0)))
            self.fault(
                "late sound", time_ms, end, f"a block {end - time_ms:.0f} ms behind the stream: its overlap dropped"
            )
            kept = samples[..., skip:]
            self.end_ms = end + 1000.0 * kept.shape[-1] / self.rate
            return kept, end, False
        gap = time_ms - end
        if gap <= FILL_MS:
            if not reported:
                self.fault("sound gap", end, time_ms, f"no sound for {gap:.0f} ms: heard as silence")
            silence = np.zeros((*samples.shape[:-1], int(round(gap * self.rate / 1000.0))), samples.dtype)
            self.end_ms = time_ms + block_ms
            return np.concatenate([silence, samples], axis=-1), end, False
        if not reported:
            self.fault("sound gap", end, time_ms, f"no sound for {gap:.0f} ms: voice activity starts again after it")
        self.end_ms = time_ms + block_ms
        return samples, time_ms, True

    def frame(self, time_ms: float, started_ms: float) -> None:
        """A frame at `time_ms` of a stream that began at `started_ms`: opens a "no sound" fault once no
        sound has come for `NO_SOUND_MS`."""
        heard = self.end_ms if self.end_ms is not None else started_ms
        if self.silent_since is None and time_ms - heard > NO_SOUND_MS:
            self.silent_since = heard
            self.fault("no sound", heard, float("inf"), "no sound comes: speech cannot be heard until it does")

    def close(self, end_ms: float) -> None:
        for fault in self.faults:
            fault["to_ms"] = min(fault["to_ms"], float(end_ms))
