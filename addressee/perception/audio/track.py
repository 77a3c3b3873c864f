"""Reading a recording's sound: a WAV, or the audio stream of a video, as float32 [channels, n] at the
project's rate (docs/speakers.md).

Decoding is PyAV's (FFmpeg), so any container it reads works (.wav, .avi, .mp4, .mkv). Resampling is
SciPy's polyphase FIR (`scipy.signal.resample_poly`), chosen over FFmpeg's resampler because it is
zero-phase (an onset keeps its time, which the voice detector's latency is measured against), it filters
every channel identically without looking at the channel layout (a 4-microphone array's WAV has no
standard layout, and the time differences between channels are what the direction finder reads), and the
same function serves arrays that never were files. `AudioChunks` cuts a file into a stream with a
causal version of the same filter, so the chunks put end to end are `read_audio`'s samples.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from math import gcd
from pathlib import Path

import av
import numpy as np
from scipy.signal import firwin, resample_poly, upfirdn

from addressee.errors import AddresseeError

#: The project's audio rate (Hz): what the voice detector and the direction finder take.
RATE = 16000

#: PCM sample types → the value that maps them to [-1, 1) (FFmpeg's own convention: full scale is 2^(bits-1)).
_SCALE = {np.dtype(np.int16): 2.0**15, np.dtype(np.int32): 2.0**31, np.dtype(np.int64): 2.0**63}


@dataclass(frozen=True)
class Audio:
    """Samples float32 [channels, n] in [-1, 1] at `rate` Hz, from `source`. `start_ms`: the time of the
    first sample on the file's clock (its first audio packet's timestamp; 0 for a WAV and for most videos)."""

    samples: np.ndarray
    rate: int
    source: str
    start_ms: float = 0.0

    @property
    def channels(self) -> int:
        return int(self.samples.shape[0])

    @property
    def duration_ms(self) -> float:
        return 1000.0 * self.samples.shape[1] / self.rate

    def mono(self) -> np.ndarray:
        """float32 [n]: the channels' mean (what the voice detector hears)."""
        return self.samples.mean(axis=0, dtype=np.float64).astype(np.float32)


def _open(path: Path) -> av.container.InputContainer:
    if not path.is_file():
        raise AddresseeError(path, "audio file is missing")
    try:
        return av.open(str(path))
    except (av.FFmpegError, UnicodeDecodeError) as err:
        raise AddresseeError(path, f"is not a readable audio or video file ({_reason(err)})") from None


def _reason(err: BaseException) -> str:
    return getattr(err, "strerror", None) or type(err).__name__


def _audio_stream(container: av.container.InputContainer, path: Path) -> av.audio.stream.AudioStream:
    if not container.streams.audio:
        raise AddresseeError(path, "has no audio stream")
    return container.streams.audio[0]


def has_audio(path: str | Path) -> bool:
    """Whether the file has an audio stream (a missing or unreadable file is an error, not `False`)."""
    path = Path(path)
    with _open(path) as container:
        return bool(container.streams.audio)


def _frame_samples(frame: av.AudioFrame) -> np.ndarray:
    """One decoded frame → float64 [channels, n] in [-1, 1], whatever its sample format."""
    data = frame.to_ndarray()
    channels = frame.layout.nb_channels
    if not frame.format.is_planar:  # interleaved: [1, n * channels]
        data = data.reshape(-1, channels).T
    if data.dtype == np.uint8:
        return (data.astype(np.float64) - 128.0) / 128.0
    if data.dtype in _SCALE:
        return data.astype(np.float64) / _SCALE[data.dtype]
    return data.astype(np.float64)


def _decode(path: Path) -> Iterator[tuple[np.ndarray, int, float]]:
    """The file's first audio stream, frame by frame: (float64 [channels, n], native rate, start_ms of the
    stream, set on the first frame). FFmpeg's errors become one line naming the file."""
    with _open(path) as container:
        stream = _audio_stream(container, path)
        start_ms: float | None = None
        try:
            for frame in container.decode(stream):
                if start_ms is None:
                    start_ms = 1000.0 * float(frame.time) if frame.time is not None else 0.0
                yield _frame_samples(frame), int(frame.sample_rate), start_ms
        except av.FFmpegError as err:
            raise AddresseeError(path, f"has an unreadable audio stream ({_reason(err)})") from None


def resample(samples: np.ndarray, rate_in: int, rate_out: int) -> np.ndarray:
    """[C, n] at `rate_in` → float32 [C, ceil(n · rate_out / rate_in)] at `rate_out`: SciPy's zero-phase
    polyphase filter (Kaiser window, β = 5), each channel alike."""
    samples = np.asarray(samples)
    if rate_in == rate_out:
        return samples.astype(np.float32, copy=False)
    step = gcd(int(rate_in), int(rate_out))
    return resample_poly(samples.astype(np.float64), rate_out // step, rate_in // step, axis=-1).astype(np.float32)


def read_audio(path: str | Path, rate: int = RATE) -> Audio:
    """The file's first audio stream, every channel, resampled to `rate` Hz.

    One line naming the file for a missing file, a file FFmpeg cannot open, one without an audio stream,
    an unreadable (corrupt) stream and a stream with no samples.
    """
    path = Path(path)
    decoded = list(_decode(path))
    if sum(samples.shape[1] for samples, _, _ in decoded) == 0:
        raise AddresseeError(path, "has an audio stream with no samples")
    _, rate_in, start_ms = decoded[0]
    samples = np.concatenate([samples for samples, _, _ in decoded], axis=1)
    return Audio(resample(samples, rate_in, rate), rate, str(path), start_ms)


class _StreamResampler:
    """`resample` applied to a signal that arrives in pieces: each output sample is computed once all the
    input it depends on has arrived, with the filter and alignment `scipy.signal.resample_poly` uses, so
    the pieces put end to end equal the whole signal resampled at once (to float rounding)."""

    def __init__(self, rate_in: int, rate_out: int):
        step = gcd(int(rate_in), int(rate_out))
        self.up, self.down = rate_out // step, rate_in // step
        # resample_poly's filter and its padding, as scipy builds them
        half_len = 10 * max(self.up, self.down)
        taps = firwin(2 * half_len + 1, 1.0 / max(self.up, self.down), window=("kaiser", 5.0)) * self.up
        pre_pad = self.down - half_len % self.down
        self.taps = np.concatenate([np.zeros(pre_pad), taps])
        self.shift = (half_len + pre_pad) // self.down  # output k is upfirdn's sample k + shift
        self.buffer: np.ndarray | None = None  # input from sample `first` on; `first` is a multiple of `down`
        self.first = 0
        self.received = 0  # input samples so far
        self.produced = 0  # output samples so far

    def _outputs(self, until: int) -> np.ndarray:
        """Output samples [produced, until) from the buffer (inputs after it count as zeros)."""
        assert self.buffer is not None
        full = upfirdn(self.taps, self.buffer, self.up, self.down, axis=-1)
        offset = self.shift - self.first * self.up // self.down
        out = full[:, self.produced + offset : until + offset]
        if out.shape[1] < until - self.produced:  # past upfirdn's own end: the zeros' part, all zero
            out = np.pad(out, ((0, 0), (0, until - self.produced - out.shape[1])))
        self.produced = until
        return out

    def push(self, samples: np.ndarray) -> np.ndarray:
        self.buffer = samples if self.buffer is None else np.concatenate([self.buffer, samples], axis=1)
        self.received += samples.shape[1]
        # output k reads input up to floor((k + shift) · down / up): ready once that index has arrived
        ready = max(self.produced, (self.received * self.up - 1) // self.down - self.shift + 1)
        out = self._outputs(ready) if ready > self.produced else np.zeros((samples.shape[0], 0))
        # keep the input the next output still reads: from ceil(((k + shift) · down − len(taps) + 1) / up)
        needed = -(-((self.produced + self.shift) * self.down - len(self.taps) + 1) // self.up)
        drop = max(0, needed - self.first) // self.down * self.down
        if drop:
            self.buffer = self.buffer[:, drop:]
            self.first += drop
        return out

    def finish(self) -> np.ndarray:
        total = -(-self.received * self.up // self.down)  # resample_poly's length, ceil(n · up / down)
        if self.buffer is None or total <= self.produced:
            return np.zeros((0 if self.buffer is None else self.buffer.shape[0], 0))
        return self._outputs(total)


class AudioChunks:
    """A file's audio as a stream: iterating gives (samples float32 [channels, n], time_ms of samples[:, 0])
    in chunks of `chunk_ms` (the last one shorter), resampled to `rate`, decoded as it goes.

    The chunks put end to end are `read_audio(path, rate).samples`. The file is checked (it exists, it has
    an audio stream) when the object is made; each iteration reads it again from the start.
    """

    def __init__(self, path: str | Path, chunk_ms: float = 100.0, rate: int = RATE):
        self.path = Path(path)
        self.rate = int(rate)
        self.chunk = int(round(chunk_ms * self.rate / 1000.0))
        if self.chunk < 1:
            raise AddresseeError(self.path, f"cannot be cut into chunks of {chunk_ms} ms (less than one sample)")
        with _open(self.path) as container:
            stream = _audio_stream(container, self.path)
            self.channels = int(stream.channels)
            self.rate_in = int(stream.rate)

    def __iter__(self) -> Iterator[tuple[np.ndarray, float]]:
        resampler = _StreamResampler(self.rate_in, self.rate) if self.rate_in != self.rate else None
        pending: list[np.ndarray] = []
        held = 0  # samples in `pending`
        sent = 0  # samples given out
        start_ms = 0.0

        def cut(final: bool) -> Iterator[tuple[np.ndarray, float]]:
            nonlocal pending, held, sent
            if not pending:
                return
            joined = np.concatenate(pending, axis=1) if len(pending) > 1 else pending[0]
            whole = held // self.chunk * self.chunk if not final else held
            for begin in range(0, whole, self.chunk):
                piece = joined[:, begin : begin + self.chunk].astype(np.float32)
                yield piece, start_ms + 1000.0 * (sent / self.rate)
                sent += piece.shape[1]
            pending, held = ([joined[:, whole:]], held - whole) if whole < held else ([], 0)

        for samples, _, start_ms in _decode(self.path):  # noqa: B007 (`cut` reads start_ms)
            out = resampler.push(samples) if resampler is not None else samples
            if out.shape[1]:
                pending.append(out)
                held += out.shape[1]
            if held >= self.chunk:
                yield from cut(final=False)
        if resampler is not None:
            tail = resampler.finish()
            if tail.shape[1]:
                pending.append(tail)
                held += tail.shape[1]
        yield from cut(final=True)
