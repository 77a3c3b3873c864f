"""From speech scores to speech segments (docs/speakers.md): the rules of Silero's offline
`get_speech_timestamps` (hysteresis between two thresholds, short blips dropped, short pauses bridged,
padding), decided causally, frame by frame, each start and end said as soon as it is certain."""

from __future__ import annotations

from typing import Literal

from addressee.perception.audio.track import RATE


class Segmenter:
    """Silero's `get_speech_timestamps_from_probs` (without its maximum segment length), decided frame by
    frame. Positions are samples at 16 kHz from the stream's start; Silero's rounding is kept (its padding
    is truncated to whole samples) so that the segments are its segments, sample for sample.

    A segment is reported once it is sure to be kept: its end can come no earlier than the first frame
    below `offset` (or the next frame), so the start is said when that bound is more than min_speech past
    it. An end is said once its padding is known: when no kept segment can start within twice the padding
    of it (then it is padded fully), or when the next one is confirmed (then the gap is shared).
    """

    def __init__(
        self, frame: int, onset: float, offset: float, min_speech_ms: float, min_silence_ms: float, pad_ms: float
    ):
        self.frame = frame
        self.onset, self.offset = onset, offset
        self.min_speech = RATE * min_speech_ms / 1000.0
        self.min_silence = RATE * min_silence_ms / 1000.0
        self.pad = RATE * pad_ms / 1000.0
        self.index = 0  # frames seen
        self.triggered = False  # inside a candidate segment
        self.start = 0  # its first frame's sample
        self.temp_end: int | None = None  # the first frame below offset since speech was last ≥ onset
        self.confirmed = False  # the candidate is sure to be kept (its start was said)
        self.last_end: int | None = None  # the last kept segment's end (unpadded)
        self.end_open = False  # ... and its padded end is not yet said
        self.events: list[tuple[Literal["start", "end"], int, int]] = []  # (kind, sample, known), for the caller

    def _confirm(self, known: int) -> None:
        if self.last_end is None:
            padded = int(max(0, self.start - self.pad))
        else:
            gap = self.start - self.last_end
            if gap < 2 * self.pad:  # close to the last one: the gap is split between them
                padded = int(max(0, self.start - gap // 2))
                if self.end_open:
                    self._close(self.last_end + int(gap // 2), known)
            else:
                padded = int(max(0, self.start - self.pad))
                if self.end_open:
                    self._close(int(self.last_end + self.pad), known)
        self.confirmed = True
        self.events.append(("start", padded, known))

    def _close(self, padded: int, known: int) -> None:
        self.end_open = False
        self.events.append(("end", padded, known))

    def _end_segment(self, end: int, known: int) -> None:
        if end - self.start > self.min_speech:
            if not self.confirmed:
                self._confirm(known)
            self.last_end, self.end_open = end, True
        self.triggered, self.confirmed, self.temp_end = False, False, None

    def step(self, probability: float, end: int | None = None) -> None:
        """One frame's score. `end`: the stream's length when this is its last (zero-padded) frame; then
        `finish` decides what this frame leaves open."""
        current = self.frame * self.index
        self.index += 1
        known = current + self.frame if end is None else end
        if probability >= self.onset and self.temp_end is not None:
            self.temp_end = None  # speech came back before the pause was long enough
        if probability >= self.onset and not self.triggered:
            self.triggered, self.start, self.confirmed = True, current, False
        elif probability < self.offset and self.triggered:
            if self.temp_end is None:
                self.temp_end = current
            if current - self.temp_end >= self.min_silence:
                self._end_segment(self.temp_end, known)
        if end is not None:
            return
        if self.triggered and not self.confirmed:
            earliest_end = self.temp_end if self.temp_end is not None else known
            if earliest_end - self.start > self.min_speech:
                self._confirm(known)
        if self.end_open and self.last_end is not None:
            earliest_start = self.start if self.triggered else known
            if earliest_start - self.last_end >= 2 * self.pad:
                self._close(int(self.last_end + self.pad), known)

    def finish(self, length: int) -> None:
        """The stream ends after `length` samples: an open segment ends there (as Silero's does, even in a
        pause shorter than min_silence), if it is long enough."""
        if self.triggered and length - self.start > self.min_speech:
            if not self.confirmed:
                self._confirm(length)
            self.last_end, self.end_open = length, True
        self.triggered, self.confirmed, self.temp_end = False, False, None
        if self.end_open and self.last_end is not None:
            self._close(int(min(length, self.last_end + self.pad)), length)
