"""The synthetic corpus's sound as files: a multichannel 16-bit WAV, and a video with the sound muxed in as
a PCM stream beside its copied frames (docs/synthetic.md#sound)."""

from __future__ import annotations

import wave
from pathlib import Path

import numpy as np

from addressee.perception.audio.track import RATE


def _pcm16(samples: np.ndarray) -> np.ndarray:
    """[channels, n] float in [-1, 1] → interleaved int16 [n, channels]."""
    return np.round(np.clip(samples, -1.0, 1.0) * 32767).astype("<i2").T.copy()


def write_wav(path: str | Path, samples: np.ndarray, rate: int = RATE) -> None:
    """16-bit PCM WAV with every channel of `samples` [channels, n]."""
    with wave.open(str(path), "wb") as out:
        out.setnchannels(samples.shape[0])
        out.setsampwidth(2)
        out.setframerate(rate)
        out.writeframes(_pcm16(samples).tobytes())


_LAYOUTS = {1: "mono", 2: "stereo", 4: "quad"}  # quad: FL FR BL BR, the NAO's front and rear pairs


def mux_audio(video: str | Path, samples: np.ndarray, rate: int, out: str | Path) -> None:
    """Write `video`'s frames (their packets copied, not re-encoded) with `samples` [channels, n] as a
    16-bit PCM audio stream to `out`; audio sample 0 sits at the video's time 0."""
    import av

    channels = samples.shape[0]
    pcm = _pcm16(samples)
    with av.open(str(video)) as source, av.open(str(out), "w") as target:
        vin = source.streams.video[0]
        vout = target.add_stream_from_template(vin)
        aout = target.add_stream("pcm_s16le", rate=rate, layout=_LAYOUTS.get(channels, f"{channels}c"))
        assert vin.time_base is not None  # a demuxed stream has one
        written = 0
        chunk = 1024

        def audio_until(stop: int) -> None:
            nonlocal written
            while written < stop:
                part = pcm[written : min(stop, written + chunk)]
                frame = av.AudioFrame.from_ndarray(part.reshape(1, -1), format="s16", layout=aout.layout)
                frame.rate, frame.pts = rate, written
                for packet in aout.encode(frame):
                    target.mux(packet)
                written += part.shape[0]

        for packet in source.demux(vin):
            if packet.dts is None:  # the demuxer's end-of-stream marker
                continue
            audio_until(min(len(pcm), int(round(float((packet.dts + 1) * vin.time_base) * rate))))
            packet.stream = vout
            target.mux(packet)
        audio_until(len(pcm))
        for packet in aout.encode(None):
            target.mux(packet)
