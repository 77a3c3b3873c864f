"""A live microphone through `sounddevice` (PortAudio), for `speech.audio=mic:<index>` (docs/speakers.md):
its blocks stamped on the stream's clock, handed to the replay as they arrive."""

from __future__ import annotations

import queue
import time
from collections.abc import Iterator

import numpy as np

from addressee.errors import AddresseeError
from addressee.perception.audio.track import RATE


class Microphone:
    """A live microphone at 16 kHz, every channel the device gives up to `channels`; its blocks are stamped
    on the clock that `clock_start` (time.monotonic()) began, the camera's."""

    def __init__(self, device: int, channels: int | None, clock_start: float):
        try:
            import sounddevice
        except OSError as err:  # the package is there, the PortAudio library is not
            raise AddresseeError(
                f"mic:{device}", f"cannot be opened: {err} (install it: apt install libportaudio2)"
            ) from None
        try:
            info = sounddevice.query_devices(device, "input")
            self.channels = int(channels or info["max_input_channels"])
            self.queue: queue.Queue = queue.Queue()
            self.clock_start = clock_start
            self.stream = sounddevice.InputStream(
                device=device, channels=self.channels, samplerate=RATE, dtype="float32", callback=self._callback
            )
            self.stream.start()
        except (ValueError, sounddevice.PortAudioError) as err:
            raise AddresseeError(f"mic:{device}", f"cannot be opened ({err})") from None
        self.received = 0
        self.first_ms: float | None = None

    def _callback(self, data, frames, when, status) -> None:
        self.queue.put((time.monotonic() - self.clock_start - frames / RATE, data.T.copy()))

    def before(self, time_ms: float) -> Iterator[tuple[np.ndarray, float]]:
        """(samples [channels, n], time_ms of the first) for each block recorded until the queue is empty,
        whatever `time_ms`: live, everything recorded by the time a frame is read was heard before it. The
        first block is stamped by the clock, the rest by their sample count (a microphone's samples follow
        on; the clock's jitter must not tear the voice detector's stream)."""
        while True:
            try:
                t, data = self.queue.get_nowait()
            except queue.Empty:
                return
            if self.first_ms is None:
                self.first_ms = 1000.0 * t
            when = self.first_ms + 1000.0 * self.received / RATE
            self.received += data.shape[1]
            yield data, when

    def close(self) -> None:
        self.stream.stop()
        self.stream.close()
