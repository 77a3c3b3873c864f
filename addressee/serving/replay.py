"""What happens when, in one place (docs/serving.md): a stream's camera frames, its sound and its turns
(who speaks when, given) in one time order, and each event handed to the streaming estimator and the
speech tracker as each needs it. `python -m addressee.estimate` and `python -m addressee.speakers` put a
recording in this one order and feed it through the same `Feed`; a robot calls the `Feed` itself, in the
order its camera and microphone deliver.

The order (`timeline`), ties included:

- a turn's start or end at time t comes before the frame shown at t: the utterance has begun, or
  ended, when that frame is on screen. At one time an end comes before a start, so that back-to-back
  turns stay two utterances;
- a block of a recording's sound comes before the frame shown at t when it starts before t (its first
  sample was heard before the frame was on screen); a block starting at t comes after that frame. A
  live microphone's blocks come as they arrive: everything recorded by the time a frame is read comes
  before it;
- a turn edge and a block of sound at one time: the turn edge first;
- after the last frame: the sound up to the stream's end (the last frame's time plus one frame
  interval), the ends of the turns still open, then the end itself (`StreamEnd`). A turn that starts
  after the last frame was never filmed and is left out.

`Feed` then gives the speech tracker every block of sound and, at most once per 80 ms grid step and
only while it asks (`wants_frame`), a frame and its people; and the estimator every frame and the
tracker's decisions, those made on a frame applied once that frame is shown. A given turn's edges go
to the estimator's `speech` from the caller. The estimator never hears the sound, nor does the tracker
see the estimator.
"""

from __future__ import annotations

import heapq
import math
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from addressee.errors import AddresseeError
from addressee.grid import FRAME_MS
from addressee.perception.audio.track import Audio, read_audio
from addressee.perception.audio.voice import BLOCK_MS
from addressee.perception.who_speaks.found import SpeechEvent
from addressee.perception.who_speaks.tracker import SpeechTracker
from addressee.serving.microphone import Microphone
from addressee.serving.utterance import Estimate, check_pose

if TYPE_CHECKING:  # the estimator's module imports the model; the speakers command never needs it
    from addressee.serving.stream import StreamingEstimator

#: How much less than a whole grid step after the last frame taken a frame may come and still be the next
#: step's: a camera at 12.5 fps sends one every 80 ms, give or take its clock's jitter, and each must count.
GRID_SLACK_MS = 1.0


@dataclass(frozen=True)
class Turn:
    """One utterance to replay: `speaker` ("left" | "right" | "alone") from `start_ms` to `end_ms`, and its
    addressee when known (for scoring)."""

    speaker: str
    start_ms: float
    end_ms: float
    addressee: str | None = None


@dataclass(frozen=True)
class FrameShown:
    """A camera frame: BGR `image`, on screen from `time_ms`, the source's frame number `index`, and its
    people when they were posed ahead (None: not yet)."""

    image: np.ndarray
    time_ms: float
    index: int
    people: list[np.ndarray] | None


@dataclass(frozen=True)
class SoundHeard:
    """A block of sound [channels, n] at 16 kHz, its first sample heard at `time_ms`."""

    samples: np.ndarray
    time_ms: float


@dataclass(frozen=True)
class TurnEdge:
    """Turn number `turn` starts (`start`) or ends at `time_ms`."""

    time_ms: float
    turn: int
    start: bool


@dataclass(frozen=True)
class StreamEnd:
    """The stream ended at `time_ms`: the last frame's time plus one frame interval."""

    time_ms: float


Event = FrameShown | SoundHeard | TurnEdge | StreamEnd


def turn_edges(turns: Sequence[Turn]) -> list[TurnEdge]:
    """Each turn's start and end in time order, ends before starts at one time."""
    edges = [TurnEdge(t.start_ms, i, True) for i, t in enumerate(turns)]
    edges += [TurnEdge(t.end_ms, i, False) for i, t in enumerate(turns)]
    return sorted(edges, key=lambda e: (e.time_ms, e.start, e.turn))


class RecordedSound:
    """A recording's sound (`Audio`), handed out in time order in blocks of `BLOCK_MS`."""

    def __init__(self, audio: Audio):
        self.audio, self.position = audio, 0

    @property
    def channels(self) -> int:
        return self.audio.channels

    def before(self, time_ms: float) -> Iterator[tuple[np.ndarray, float]]:
        """(samples [channels, n], time_ms of the first) for each block not yet given that starts before
        `time_ms`."""
        block = BLOCK_MS * self.audio.rate // 1000
        n = self.audio.samples.shape[1]
        while self.position < n and 1000.0 * self.position / self.audio.rate < time_ms:
            chunk = self.audio.samples[:, self.position : self.position + block]
            yield chunk, 1000.0 * self.position / self.audio.rate
            self.position += chunk.shape[1]


Sound = RecordedSound | Microphone


def open_audio(settings: dict, video: str | int, clock_start: float | None = None) -> Sound | None:
    """The sound that goes with `video`: `speech.audio` (a WAV, or mic:<index> live), else the video's own
    track; None when the video has none (the mouths alone then say who speaks)."""
    source = settings.get("audio")
    if isinstance(source, str) and source.startswith("mic:"):
        index = source[4:]
        if not index.isdigit():
            raise AddresseeError("speech.audio", f"is {source!r}; a microphone is mic:<device index>, e.g. mic:0")
        return Microphone(int(index), None, clock_start if clock_start is not None else time.monotonic())
    if source is not None:
        return RecordedSound(read_audio(source))
    if isinstance(video, int) or str(video).isdigit():
        return None  # a camera: no sound unless a microphone is named
    from addressee.perception.audio.track import has_audio

    return RecordedSound(read_audio(str(video))) if has_audio(str(video)) else None


def timeline(
    frames: Iterable[tuple[np.ndarray, float, int, list[np.ndarray] | None]],
    frame_ms: float,
    sound: Sound | None = None,
    turns: Sequence[Turn] = (),
) -> Iterator[Event]:
    """Frames `(image, time_ms, index, people or None)`, `sound` and `turns` as one stream of events in the
    order the module describes. `frame_ms`: the source's frame interval (the stream ends one after the
    last frame)."""
    edges, e = turn_edges(turns), 0
    end_ms = 0.0

    def heard(until_ms: float) -> Iterator[Event]:
        if sound is not None:
            yield from (SoundHeard(samples, when) for samples, when in sound.before(until_ms))

    for image, t, k, people in frames:
        due: list[Event] = []
        while e < len(edges) and edges[e].time_ms <= t:
            due.append(edges[e])
            e += 1
        yield from heapq.merge(due, heard(t), key=_time)  # merge is stable: at one time, the turn edge first
        yield FrameShown(image, t, k, people)
        end_ms = t + frame_ms
    ends: list[Event] = [edge for edge in edges[e:] if not edge.start]
    yield from heapq.merge(ends, heard(end_ms), key=_time)
    yield StreamEnd(end_ms)


def _time(event: Event) -> float:
    return event.time_ms


class GridThrottle:
    """At most one frame per 80 ms grid step: `take(time_ms, wanted)` is True for a frame a grid step (less
    `GRID_SLACK_MS`) after the last one taken, when `wanted()` also says so; the frame then counts as taken.
    A frame an utterance samples (`sampled`) may be taken half a step after the last: so the frames looked
    at fall into the utterance's grid phase, and one pose serves both (at 25 fps the two phases differ)."""

    def __init__(self) -> None:
        self.last_ms = -math.inf

    @staticmethod
    def due(time_ms: float, last_ms: float, sampled: bool = False) -> bool:
        step = FRAME_MS / 2 if sampled else FRAME_MS
        return time_ms - last_ms >= step - GRID_SLACK_MS

    def take(self, time_ms: float, wanted: Callable[[], bool], sampled: bool = False) -> bool:
        if not self.due(time_ms, self.last_ms, sampled) or not wanted():
            return False
        self.last_ms = time_ms
        return True


People = list[np.ndarray] | Callable[[], list[np.ndarray]] | None


class Feed:
    """One stream's events handed to a `StreamingEstimator` and a `SpeechTracker`, either of them optional:

        feed = Feed(estimator, tracker)               # live: the robot's camera and microphone
        estimates = feed.sound(samples, time_ms)      # as each block of sound arrives
        estimates = feed.frame(image, time_ms)        # as each frame arrives (people: see `frame`)
        estimates = feed.end(time_ms)                 # the stream stopped

    With both, the estimator keeps the frames a late-named speaker may still start on (the tracker's
    `lookback_ms`). Without an estimator (`python -m addressee.speakers`) nothing is estimated and the
    tracker's decisions stay in `tracker.found`. `posed` and `pose_seconds` count the people this feed
    posed itself (without an estimator, whose own pose source counts them otherwise)."""

    def __init__(self, estimator: StreamingEstimator | None = None, tracker: SpeechTracker | None = None):
        self.estimator, self.tracker = estimator, tracker
        self.looks = GridThrottle()  # the frames the tracker looks at
        self.asked: deque[float] = deque(maxlen=16)  # the frames a worker posing ahead asked about
        self.posed, self.pose_seconds = 0, 0.0
        if estimator is not None and tracker is not None:
            estimator.keep_frames(tracker.lookback_ms())

    def needs_people(self, time_ms: float) -> bool:
        """Whether the frame at `time_ms`, not pushed yet, will need its people: an open utterance will
        sample it, or the tracker will look at it (it wants frames, and the look-throttle run over the
        frames asked about since the last one it looked at takes this one). A worker that poses frames
        ahead (`recording.Ahead`) has it asked a few frames early (on the loop's thread, two frames ahead,
        when repeatable; else on its own, as it reaches the frame), so that it poses the very frames this
        feed will use, not ones out of phase with them; a wrong guess costs one pose."""
        self.asked.append(time_ms)
        if self._sampled(time_ms):
            return True
        tracker = self.tracker
        if tracker is None or not tracker.wants_frame():
            return False
        last = self.looks.last_ms
        for t in [t for t in self.asked if t > last]:  # the frames decoded ahead, this one last
            last = t if GridThrottle.due(t, last, self._sampled(t)) else last
        return last == time_ms

    def _sampled(self, time_ms: float) -> bool:
        """Whether an open utterance will sample the frame at `time_ms` (shown until the next is due)."""
        estimator = self.estimator
        return estimator is not None and estimator.samples_between(time_ms, time_ms + estimator.interval_ms)

    def sound(self, samples: np.ndarray, time_ms: float) -> list[Estimate]:
        """A block of sound [channels, n] at 16 kHz (or [n] mono), its first sample at `time_ms`: to the
        tracker; returns the estimates its decisions completed (usually none)."""
        if self.tracker is None:
            raise AddresseeError("sound", "needs a speech tracker: build the feed with tracker=")
        return self._decided(self.tracker.push_audio(samples, time_ms))

    def frame(self, image: np.ndarray, time_ms: float, people: People = None) -> list[Estimate]:
        """A camera frame (BGR uint8 [H, W, 3], time in ms) and its people: COCO-18 poses in pixels, a
        function that finds them (without an estimator, called only on the frames the tracker looks at),
        or None (the estimator's pose source finds them when they are needed). Returns the estimates this
        frame completed."""
        estimator, tracker = self.estimator, self.tracker
        decided: list[SpeechEvent] = []
        in_order = estimator is None or estimator.accepts(time_ms)
        if tracker is not None and in_order and self.looks.take(time_ms, tracker.wants_frame, self._sampled(time_ms)):
            people = self._posed(image, people)
            decided = tracker.push_frame(image, time_ms, people)
        if estimator is None:
            return []
        if callable(people):
            people = self._posed(image, people)
        return estimator.push(image, time_ms, people, decided)

    def end(self, time_ms: float) -> list[Estimate]:
        """The stream ended at `time_ms`: the tracker's open stretch ends there, then every utterance does
        and its last windows come out."""
        decided = self.tracker.close(time_ms) if self.tracker is not None else []
        if self.estimator is None:
            return []
        return self.estimator.speech_found(decided) + self.estimator.close()

    def _decided(self, decided: list[SpeechEvent]) -> list[Estimate]:
        return self.estimator.speech_found(decided) if self.estimator is not None else []

    def _posed(self, image: np.ndarray, people: People) -> list[np.ndarray]:
        if people is None:
            if self.estimator is None:
                raise AddresseeError("frame", "without people needs a pose source: pass them, or a function")
            return self.estimator.pose(image)
        if callable(people):
            start = time.perf_counter()
            people = people()
            self.pose_seconds += time.perf_counter() - start
            self.posed += 1
        return [check_pose(p) for p in people]
