"""Voice activity: when someone speaks, from the sound alone (docs/speakers.md).

A detector (`vad`: Silero VAD or WebRTC's) gives a speech score per frame; the segmenter (`segmenter`)
turns the scores into speech segments with the rules of Silero's offline `get_speech_timestamps`, but
causally: `VoiceActivity` takes the sound as it comes and says each segment's start and end as soon as
they are certain, with the stream time at which they became so. The offline `detect_speech` is that
stream read to its end, so a file and a live stream give the same segments.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Literal

import numpy as np

from addressee.perception.audio.segmenter import Segmenter
from addressee.perception.audio.track import RATE, resample
from addressee.perception.audio.vad import FRAME_SAMPLES, SileroVAD, WebRtcVAD

#: Where a voice setting lives in the configuration (its errors name it).
CONFIG_KEY = "speech.voice"
#: A recording's sound reaches the voice detector in blocks of this many ms: three of Silero's frames
#: (3 × 512 samples at 16 kHz, 96 ms), short enough that a decision waits little on a block's end.
BLOCK_MS = 3 * FRAME_SAMPLES["silero"] * 1000 // RATE


@dataclass(frozen=True)
class VoiceConfig:
    """How speech is found. The defaults are those of Silero's `get_speech_timestamps`.

    backend: "silero" (the network; robust to noise) or "webrtc" (energy-based; fast, fires on noise).
    onset: a frame whose score is ≥ onset starts speech (Silero's `threshold`, 0.5).
    offset: once in speech, a frame below offset may end it (Silero's `neg_threshold`, its default
        threshold − 0.15 = 0.35): scores between the two keep the current state (hysteresis).
    min_speech_ms: a segment of this length or shorter is dropped (`min_speech_duration_ms`, 250).
    min_silence_ms: speech ends only when this long has passed since the first frame below offset
        without a frame reaching onset; shorter pauses are bridged (`min_silence_duration_ms`, 100).
    pad_ms: each segment widened by this on both sides, or by half the gap where two are closer than
        twice it (`speech_pad_ms`, 30).
    webrtc_mode: WebRTC's aggressiveness 0–3, 3 rejecting the most non-speech (2 here; WebRTC's own
        default is 0, the most permissive).
    threads: ONNX Runtime's intra-op threads for Silero (1: the model is small, one core suffices).
    """

    backend: Literal["silero", "webrtc"] = "silero"
    onset: float = 0.5
    offset: float = 0.35
    min_speech_ms: float = 250.0
    min_silence_ms: float = 100.0
    pad_ms: float = 30.0
    webrtc_mode: int = 2
    threads: int = 1

    def __post_init__(self) -> None:
        # the constraints are the schema's (conf/speech's `voice` block), checked the same way here for a
        # Python caller's settings as for a command's config
        from addressee.schemas import check_block
        from addressee.schemas.speech import Voice

        check_block(Voice, asdict(self), CONFIG_KEY)

    @property
    def frame_samples(self) -> int:
        return FRAME_SAMPLES[self.backend]


@dataclass(frozen=True)
class VoiceEvent:
    """Speech starts or ends at `time_ms` (padded, on the stream's clock); `known_ms`: the stream time at
    which that became certain (its latency is known_ms minus the true onset or end)."""

    kind: Literal["start", "end"]
    time_ms: float
    known_ms: float


def voice_model(config: VoiceConfig) -> Callable[[np.ndarray], float]:
    """The detector `config.backend` names."""
    return SileroVAD(config.threads) if config.backend == "silero" else WebRtcVAD(config.webrtc_mode)


class VoiceActivity:
    """Voice activity over a stream of mono float32 samples at 16 kHz.

    `push(samples, time_ms)` (time of samples[0]; the first push sets the stream's clock, later ones must
    follow on) → the `VoiceEvent`s decided by them; `flush()` ends the stream and any open segment. After a
    flush the next push starts a new stream. `model`: any callable from a frame (`config.frame_samples`
    samples) to a speech score, instead of the backend's detector (with `reset()` if it keeps state).
    `active`: speech may be going on now. `probabilities`: (frame start times ms [F], scores [F]) of the
    current or last stream; `seconds`: time spent in the model, all streams together.
    """

    def __init__(self, config: VoiceConfig | None = None, model: Callable[[np.ndarray], float] | None = None):
        self.config = config or VoiceConfig()
        self.model = model if model is not None else voice_model(self.config)
        self.frame = self.config.frame_samples
        self.seconds = 0.0
        self._start_stream()

    def _start_stream(self) -> None:
        self.origin_ms: float | None = None
        self.received = 0  # samples pushed
        self.buffer = np.zeros(0, dtype=np.float32)  # samples not yet in a frame
        c = self.config
        self.segmenter = Segmenter(self.frame, c.onset, c.offset, c.min_speech_ms, c.min_silence_ms, c.pad_ms)
        self.scores: list[float] = []
        self.ended = False
        reset = getattr(self.model, "reset", None)
        if callable(reset):
            reset()

    @property
    def active(self) -> bool:
        """Whether speech may be going on now: a frame reached onset and no pause has ended it yet (the
        segment may still prove too short to keep)."""
        return self.segmenter.triggered

    @property
    def probabilities(self) -> tuple[np.ndarray, np.ndarray]:
        origin = self.origin_ms or 0.0
        times = origin + np.arange(len(self.scores)) * (1000.0 * self.frame / RATE)
        return times, np.asarray(self.scores, dtype=np.float32)

    def _ms(self, sample: int) -> float:
        return (self.origin_ms or 0.0) + 1000.0 * sample / RATE

    def _run(self, chunk: np.ndarray, end: int | None = None) -> None:
        began = time.perf_counter()
        score = float(self.model(chunk))
        self.seconds += time.perf_counter() - began
        self.scores.append(score)
        self.segmenter.step(score, end)

    def _drain(self) -> list[VoiceEvent]:
        events = [VoiceEvent(kind, self._ms(at), self._ms(known)) for kind, at, known in self.segmenter.events]
        self.segmenter.events.clear()
        return events

    def push(self, samples: np.ndarray, time_ms: float) -> list[VoiceEvent]:
        if self.ended:
            self._start_stream()
        samples = np.asarray(samples, dtype=np.float32)
        if samples.ndim != 1:
            raise ValueError(f"VoiceActivity.push takes mono samples [n], not shape {samples.shape}")
        if self.origin_ms is None:
            self.origin_ms = float(time_ms)
        elif abs(time_ms - self._ms(self.received)) > 1000.0 * self.frame / RATE:
            raise ValueError(
                f"VoiceActivity.push: samples at {time_ms} ms do not follow on from the stream, "
                f"which is at {self._ms(self.received):.1f} ms"
            )
        self.received += samples.size
        data = np.concatenate([self.buffer, samples]) if self.buffer.size else samples
        whole = data.size // self.frame * self.frame
        for begin in range(0, whole, self.frame):
            self._run(data[begin : begin + self.frame])
        self.buffer = data[whole:].copy()
        return self._drain()

    def flush(self, time_ms: float | None = None) -> list[VoiceEvent]:
        """End the stream after the samples pushed (the last partial frame zero-padded, as Silero's offline
        pass does); `time_ms`, if later, extends it with silence up to that time."""
        events: list[VoiceEvent] = []
        if time_ms is not None and self.origin_ms is not None:
            missing = int(round((time_ms - self._ms(self.received)) * RATE / 1000.0))
            if missing > 0:
                events += self.push(np.zeros(missing, dtype=np.float32), self._ms(self.received))
        if self.buffer.size:
            self._run(np.pad(self.buffer, (0, self.frame - self.buffer.size)), end=self.received)
        self.segmenter.finish(self.received)
        self.ended = True  # the scores stay readable until the next stream
        return events + self._drain()


def segments(events: list[VoiceEvent]) -> list[tuple[float, float]]:
    """Start/end events → (start_ms, end_ms) pairs."""
    pairs, start = [], None
    for event in events:
        if event.kind == "start":
            start = event.time_ms
        elif start is not None:
            pairs.append((start, event.time_ms))
            start = None
    return pairs


def detect_speech(
    samples: np.ndarray,
    rate: int = RATE,
    config: VoiceConfig | None = None,
    model: Callable[[np.ndarray], float] | None = None,
) -> list[tuple[float, float]]:
    """Speech segments (start_ms, end_ms) in mono `samples` [n] at `rate` Hz: the stream read at once."""
    samples = np.asarray(samples)
    if samples.ndim != 1:
        raise ValueError(f"detect_speech takes mono samples [n], not shape {samples.shape}: use Audio.mono()")
    mono = resample(samples[None], rate, RATE)[0]
    stream = VoiceActivity(config or VoiceConfig(), model)
    events = stream.push(mono, 0.0) + stream.flush()
    return segments(events)
