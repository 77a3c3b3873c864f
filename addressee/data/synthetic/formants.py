"""The synthetic corpus's formant synthesiser: an utterance's plan (`speech_plan.Speech`) said by a voice
(docs/synthetic.md#sound).

A glottal pulse train (Rosenberg pulses with jitter and shimmer, breath noise) goes through a cascade of
five formant resonators (F1–F3 from the plan), and noise for the consonants through their own spectrum;
the time-varying filters are applied frame by frame in the frequency domain (weighted overlap-add).
"""

from __future__ import annotations

import numpy as np

from addressee.data.synthetic.speech_plan import TRACK_MS, Speech, Voice
from addressee.perception.audio.track import RATE

_FRAME, _HOP = 512, 128  # the time-varying filters' frames: 32 ms, every 8 ms
_HIGHER = np.array([3500.0, 4500.0])  # F4, F5 before the formant scale
_BANDWIDTHS = np.array([70.0, 90.0, 140.0, 220.0, 300.0])


def _rosenberg(phase: np.ndarray, open_quotient: float) -> np.ndarray:
    """Glottal flow over one period (phase 0..1): rising for 70 % of the open phase, closing for 30 %."""
    rise, fall = 0.7 * open_quotient, 0.3 * open_quotient
    flow = np.zeros_like(phase)
    up = phase < rise
    flow[up] = 0.5 * (1.0 - np.cos(np.pi * phase[up] / rise))
    down = (phase >= rise) & (phase < rise + fall)
    flow[down] = np.cos(0.5 * np.pi * (phase[down] - rise) / fall)
    return flow


def _resonators(freq: np.ndarray, formants: np.ndarray, bandwidths: np.ndarray, rate: int) -> np.ndarray:
    """The cascade's frequency response [frames, bins]: one two-pole resonator per formant (unit gain at
    0 Hz, Klatt's), formants [frames, K] and bandwidths [K] in Hz."""
    z1 = np.exp(-2j * np.pi * freq / rate)[None, :]
    response = np.ones((formants.shape[0], freq.size), np.complex128)
    for k in range(formants.shape[1]):
        r = np.exp(-np.pi * bandwidths[k] / rate)
        c = (2 * r * np.cos(2 * np.pi * formants[:, k] / rate))[:, None]
        response *= (1 - c + r * r) / (1 - c * z1 + r * r * z1 * z1)
    return response


def synthesise(speech: Speech, voice: Voice, rng: np.random.Generator, rate: int = RATE) -> np.ndarray:
    """The utterance's waveform [n] (float32, RMS 0.1), from `speech.start_ms` to `speech.end_ms`."""
    n = int(round((speech.end_ms - speech.start_ms) * rate / 1000.0))
    grid = np.arange(len(speech.voicing)) * TRACK_MS * rate / 1000.0
    at = np.arange(n)
    track = lambda values: np.interp(at, grid, values)  # noqa: E731
    voicing, noise, aspiration = track(speech.voicing), track(speech.noise), track(speech.aspiration)
    # glottal pulses: f0 with jitter, an amplitude per period with shimmer; breath noise pulsed with them
    hold = max(1, int(0.008 * rate))
    jitter = np.repeat(rng.normal(0, voice.jitter, n // hold + 1), hold)[:n]
    f0 = voice.f0_hz * track(speech.pitch) * (1.0 + jitter)
    phase = np.cumsum(f0 / rate)
    period = phase.astype(np.int64)
    flow = _rosenberg(phase - period, voice.open_quotient)
    flow *= np.exp(rng.normal(0, voice.shimmer, period[-1] + 1))[period]
    source = np.diff(flow, prepend=0.0) * voicing  # lip radiation: the flow's derivative
    breath = rng.normal(0, 1, n) * (voice.breathiness * voicing * (0.4 + flow) * 0.08 + aspiration * 0.03)
    frication = rng.normal(0, 1, n) * noise * 0.035
    # time-varying filters, frame by frame (weighted overlap-add)
    window = np.sqrt(np.hanning(_FRAME + 1)[:-1])
    pad = _FRAME
    frames_v = _frames(np.pad(source + breath, pad), window)
    frames_n = _frames(np.pad(frication, pad), window)
    centres = np.clip(np.arange(frames_v.shape[0]) * _HOP + _FRAME // 2 - pad, 0, n - 1)
    freq = np.fft.rfftfreq(_FRAME, 1.0 / rate)
    scale = voice.formant_scale
    formants = np.column_stack(
        [track(speech.formants[:, k])[centres] for k in range(3)] + [np.full(len(centres), f) for f in _HIGHER]
    )
    vocal = _resonators(freq, formants * scale, _BANDWIDTHS * (0.8 + 0.2 * scale), rate)
    centre = np.interp(centres, grid, speech.noise_hz[:, 0])[:, None]
    width = np.interp(centres, grid, speech.noise_hz[:, 1])[:, None]
    hiss = 1.0 / np.sqrt(1.0 + ((freq[None, :] - centre) / (0.5 * width)) ** 2)
    hiss *= (freq / (0.4 * centre)) ** 2 / (1.0 + (freq / (0.4 * centre)) ** 2)
    spectrum = np.fft.rfft(frames_v, axis=1) * vocal + np.fft.rfft(frames_n, axis=1) * hiss
    out = _overlap_add(np.fft.irfft(spectrum, _FRAME, axis=1) * window)[pad : pad + n]
    rms = float(np.sqrt(np.mean(out**2)))
    return (out * (0.1 / rms if rms > 0 else 0.0)).astype(np.float32)


def _frames(x: np.ndarray, window: np.ndarray) -> np.ndarray:
    count = (len(x) - _FRAME) // _HOP + 1
    return np.lib.stride_tricks.sliding_window_view(x, _FRAME)[::_HOP][:count] * window


def _overlap_add(frames: np.ndarray) -> np.ndarray:
    """Sum frames placed every _HOP samples; the sqrt-Hann windows' squares add up to _FRAME / _HOP / 2."""
    per = _FRAME // _HOP
    count = frames.shape[0]
    out = np.zeros((count + per) * _HOP)
    for j in range(per):
        chunk = frames[j::per].reshape(-1)
        out[j * _HOP : j * _HOP + chunk.size] += chunk
    return out / (per / 2.0)
