"""The synthetic corpus's sound track: each utterance spoken by a formant synthesiser, in a room, heard by
the robot's microphones (docs/synthetic.md#sound).

- **Voice** (`speaker_voice`): per speaker a pitch (95–140 Hz or 170–230 Hz), a vocal-tract length (formant
  scale), breathiness, jitter and shimmer.
- **Speech plan** (`plan_speech`): syllables of about 120–300 ms that cover the utterance's span, each an
  optional consonant (fricative, stop, nasal or approximant), a vowel and sometimes a coda, with formant
  transitions, a pitch contour (declination, accents, a final fall or rise) and pauses between syllables
  shorter than 80 ms (a voice-activity detector that waits 100 ms of silence sees one stretch). Its
  amplitude envelope (`Speech.envelope`) is what opens the rendered speaker's mouth.
- **Synthesis** (`synthesise`): a glottal pulse train (Rosenberg pulses with jitter and shimmer, breath
  noise) through a cascade of five formant resonators (F1–F3 from the plan), and noise for the consonants
  through their own spectrum; the time-varying filters are applied frame by frame in the frequency domain.
- **Room** (`draw_room`, `slot_sound`): a shoebox room (pyroomacoustics' image-source model, RT60 drawn
  0.25–0.5 s) with the robot's microphones at its camera and each speaker at their bearing in the image,
  1.5–2.2 m away at mouth height; the robot's fan adds spatially white noise at 15–25 dB SNR.

Every draw comes from generators of its own, seeded from the slot's key and never from the slot's
random stream, so adding sound changes no pose, gaze or frame other than the mouth.
"""

from __future__ import annotations

import math
import wave
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
from scipy.signal import fftconvolve, lfilter

from addressee.data.synthetic.scene import HEIGHT, WIDTH, Speaker
from addressee.perception.audio import RATE
from addressee.perception.microphones import NAO_CAMERA_HFOV, bearing_deg, focal_px, mic_array

#: (seed, slot index, generator version): what every generator of a slot's sound is seeded from.
SlotKey = tuple[int, int, int]
_PLAN, _SYNTHESIS, _VOICE, _ROOM = 7, 8, 9, 10  # one generator per purpose, apart from one another

ROOM_M = (6.0, 5.0, 3.0)
CAMERA_M = (1.4, 2.5, 1.2)  # the robot's camera in the room, looking along +x (its left is +y)
#: The mouth measure for the drawn faces (recording.json): Face Mesh finds few of them (docs/speakers.md).
MOUTH_BACKEND = "pixels"
MAX_ORDER = 25  # image-source reflections: the RIRs' measured T30 within 10 % of the drawn RT60, in ≈ 50 ms
_MS = 1.0  # the plan's tracks are sampled every millisecond


def _rng(key: SlotKey, *stream: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([*key, *stream]))


# ------------------------------------------------------------------------------------------ voice


@dataclass(frozen=True)
class Voice:
    f0_hz: float  # mean pitch
    formant_scale: float  # vocal-tract length: every formant × this
    breathiness: float  # share of breath noise in the voiced source
    jitter: float  # relative period perturbation
    shimmer: float  # relative amplitude perturbation per period
    open_quotient: float  # the glottis's open share of each period (higher = softer, breathier)
    tempo: float  # syllable rate, syllables per second


def speaker_voice(key: SlotKey, side: int) -> Voice:
    """Speaker `side`'s voice in the slot of `key`: a lower or higher voice, with its own timbre."""
    rng = _rng(key, _VOICE, side)
    high = rng.random() < 0.5
    return Voice(
        f0_hz=float(rng.uniform(170, 230) if high else rng.uniform(95, 140)),
        formant_scale=float(rng.uniform(1.12, 1.22) if high else rng.uniform(0.95, 1.05)),
        breathiness=float(rng.uniform(0.03, 0.12)),
        jitter=float(rng.uniform(0.005, 0.015)),
        shimmer=float(rng.uniform(0.03, 0.08)),
        open_quotient=float(rng.uniform(0.5, 0.7)),
        tempo=float(rng.uniform(4.2, 5.5)),
    )


# ------------------------------------------------------------------------------------------ speech plan

#: Vowels: F1, F2, F3 (Hz, an adult male's; Peterson & Barney) and how far the jaw opens (0..1).
VOWELS: dict[str, tuple[float, float, float, float]] = {
    "i": (270, 2290, 3010, 0.35),
    "ɪ": (390, 1990, 2550, 0.45),
    "ɛ": (530, 1840, 2480, 0.65),
    "æ": (660, 1720, 2410, 0.9),
    "ɑ": (730, 1090, 2440, 1.0),
    "ɔ": (570, 840, 2410, 0.8),
    "ʊ": (440, 1020, 2240, 0.45),
    "u": (300, 870, 2240, 0.35),
    "ʌ": (640, 1190, 2390, 0.8),
    "ə": (500, 1500, 2500, 0.55),
}


@dataclass(frozen=True)
class Consonant:
    kind: str  # "fricative", "stop", "nasal", "approximant", "aspirate"
    voiced: bool
    locus: tuple[float, float, float]  # the formants the vowel's transitions start from or head to
    noise_hz: float = 0.0  # the centre of its noise's spectrum (fricatives, stop bursts)
    noise_bw: float = 0.0
    level: float = 0.0  # its noise's (fricative, burst) or voicing's (nasal, approximant) amplitude


CONSONANTS: dict[str, Consonant] = {
    "s": Consonant("fricative", False, (300, 1700, 2600), 5500, 2500, 0.45),
    "ʃ": Consonant("fricative", False, (300, 1900, 2500), 3200, 1800, 0.5),
    "f": Consonant("fricative", False, (300, 1000, 2300), 5000, 6000, 0.15),
    "z": Consonant("fricative", True, (300, 1700, 2600), 5500, 2500, 0.25),
    "v": Consonant("fricative", True, (300, 1000, 2300), 5000, 6000, 0.1),
    "h": Consonant("aspirate", False, (500, 1500, 2500), level=0.3),
    "p": Consonant("stop", False, (300, 800, 2200), 1000, 2000, 0.5),
    "t": Consonant("stop", False, (300, 1800, 2700), 4200, 3000, 0.55),
    "k": Consonant("stop", False, (300, 2000, 2400), 2200, 1200, 0.55),
    "b": Consonant("stop", True, (300, 800, 2200), 1000, 2000, 0.3),
    "d": Consonant("stop", True, (300, 1800, 2700), 4200, 3000, 0.3),
    "g": Consonant("stop", True, (300, 2000, 2400), 2200, 1200, 0.3),
    "m": Consonant("nasal", True, (280, 1000, 2300), level=0.3),
    "n": Consonant("nasal", True, (280, 1600, 2600), level=0.3),
    "l": Consonant("approximant", True, (360, 1100, 2700), level=0.5),
    "r": Consonant("approximant", True, (420, 1250, 1600), level=0.5),
    "w": Consonant("approximant", True, (300, 700, 2200), level=0.45),
    "j": Consonant("approximant", True, (280, 2200, 3000), level=0.45),
}
_ONSETS = list(CONSONANTS) + [""] * 4  # a fifth of syllables start with their vowel
_CODAS = ["n", "m", "s", "l", "r", "t", "k", "z"] + [""] * 12
MAX_GAP_MS = 75  # the longest silence inside an utterance (between syllables, and a stop's closure with it)


@dataclass(frozen=True)
class Syllable:
    start_ms: float
    end_ms: float
    onset: str  # a CONSONANTS key or ""
    vowel: str
    coda: str
    stress: float  # 0..1


@dataclass(frozen=True)
class Speech:
    """One utterance's plan: its syllables and, every millisecond from `start_ms`, the tracks the
    synthesiser follows."""

    start_ms: float
    end_ms: float
    syllables: tuple[Syllable, ...]
    voicing: np.ndarray = field(repr=False)  # [T] voiced source amplitude 0..1
    noise: np.ndarray = field(repr=False)  # [T] frication (and stop burst) amplitude
    aspiration: np.ndarray = field(repr=False)  # [T] breath through the vocal tract (/h/, a stop's release)
    noise_hz: np.ndarray = field(repr=False)  # [T, 2] frication spectrum: centre and bandwidth
    formants: np.ndarray = field(repr=False)  # [T, 3] F1–F3 (Hz, before the voice's formant scale)
    pitch: np.ndarray = field(repr=False)  # [T] relative f0 (× the voice's f0)

    @property
    def amplitude(self) -> np.ndarray:
        """[T] the plan's amplitude envelope, 0..1: the loudest of its sources at each millisecond."""
        return np.clip(np.maximum(self.voicing, self.noise + self.aspiration), 0.0, 1.0)

    def envelope(self, t_ms):
        """The amplitude envelope at time(s) `t_ms` (0 outside the utterance): how far the mouth is open."""
        grid = self.start_ms + _MS * np.arange(len(self.voicing))
        value = np.interp(t_ms, grid, self.amplitude, left=0.0, right=0.0)
        return float(value) if np.ndim(value) == 0 else value


def _smooth(track: np.ndarray, width_ms: float, edge: Literal["constant", "edge"] = "constant") -> np.ndarray:
    """A raised-cosine moving average along the first axis; beyond the ends an amplitude is 0 (speech sets
    in and dies away) and a frequency is held (`edge="edge"`)."""
    n = max(1, int(round(width_ms / _MS)))
    if n < 3:
        return track
    kernel = np.hanning(n + 2)[1:-1]
    kernel /= kernel.sum()
    pad = [(n, n)] + [(0, 0)] * (track.ndim - 1)
    padded = np.pad(track, pad, mode=edge)
    if track.ndim == 1:
        return np.convolve(padded, kernel, mode="same")[n:-n]
    return np.stack([np.convolve(padded[:, j], kernel, mode="same")[n:-n] for j in range(track.shape[1])], 1)


def plan_speech(rng: np.random.Generator, start_ms: float, end_ms: float, voice: Voice) -> Speech:
    """Syllables that fill [start_ms, end_ms] and the tracks that say them."""
    span = float(end_ms - start_ms)
    count = max(1, int(round(span * voice.tempo / 1000.0)))
    weights = rng.uniform(0.7, 1.3, count)
    durations = span * weights / weights.sum()
    onsets = [_ONSETS[int(rng.integers(len(_ONSETS)))] for _ in range(count)]
    vowels = list(VOWELS)
    T = int(round(span / _MS))
    voicing, noise, aspiration = np.zeros(T), np.zeros(T), np.zeros(T)
    noise_hz = np.tile([5000.0, 3000.0], (T, 1))
    formants = np.tile([500.0, 1500.0, 2500.0], (T, 1))
    accents = np.zeros(T)
    syllables = []
    t0 = 0.0
    for i in range(count):
        d = float(durations[i])
        onset = onsets[i] if d >= 110 else ""
        coda = _CODAS[int(rng.integers(len(_CODAS)))] if d >= 170 else ""
        vowel = vowels[int(rng.integers(len(vowels)))]
        stress = float(rng.uniform(0.75, 1.0) if rng.random() < 0.35 else rng.uniform(0.5, 0.75))
        # a pause after the syllable; with a stop next, its closure shares the pause's silence budget
        nxt = CONSONANTS.get(onsets[i + 1]) if i + 1 < count else None
        gap = 0.0
        if i + 1 < count and rng.random() < 0.3:
            budget = MAX_GAP_MS - (60 if nxt is not None and nxt.kind == "stop" else 0)
            gap = float(rng.uniform(10, max(12, budget))) if budget > 15 else 0.0
        gap = min(gap, 0.25 * d)
        syllables.append(Syllable(start_ms + t0, start_ms + t0 + d, onset, vowel, coda, stress))
        _say_syllable(
            rng, (voicing, noise, aspiration, noise_hz, formants, accents), t0, d - gap, onset, vowel, coda, stress
        )
        t0 += d
    # the pitch: declination over the utterance, accents on stressed vowels, a final fall (or a question's
    # rise), and a slow wander
    x = np.linspace(0.0, 1.0, T)
    final = np.clip((x - 1.0) * span / 250.0 + 1.0, 0.0, 1.0)  # the last 250 ms
    turn = -0.12 if rng.random() < 0.75 else 0.18
    wander = _smooth(rng.normal(0, 1, T), 150, "edge")
    wander /= max(float(wander.std()), 1e-9)
    pitch = (1.08 - 0.18 * x) * (1.0 + 0.16 * _smooth(accents, 80)) * (1.0 + turn * final) * (1.0 + 0.03 * wander)
    return Speech(
        float(start_ms),
        float(end_ms),
        tuple(syllables),
        _smooth(voicing, 12),
        _smooth(noise, 6),
        _smooth(aspiration, 10),
        _smooth(noise_hz, 10, "edge"),
        _smooth(formants, 30, "edge"),
        pitch,
    )


def _say_syllable(rng, tracks, t0: float, d: float, onset: str, vowel: str, coda: str, stress: float) -> None:
    """Write one syllable (from t0, sounding for d ms) into the plan's tracks."""
    voicing, noise, aspiration, noise_hz, formants, accents = tracks
    ms = lambda t: int(round(t / _MS))  # noqa: E731
    T = len(voicing)
    a, end = ms(t0), min(T, ms(t0 + d))
    f1, f2, f3, openness = VOWELS[vowel]
    level = stress * (0.4 + 0.6 * openness)  # open vowels are louder, by less than the jaw's range
    c = CONSONANTS.get(onset)
    v0 = a  # where the vowel starts
    if c is not None:
        if c.kind == "stop":
            closure = float(rng.uniform(35, 55))
            b = min(end, a + ms(closure))
            voicing[a:b] = 0.08 if c.voiced else 0.0  # the voice bar of a voiced stop's closure
            burst = min(end, b + ms(12))
            noise[b:burst] = c.level
            noise_hz[a:burst] = (c.noise_hz, c.noise_bw)
            v0 = burst
            if not c.voiced:  # aspiration before the voice sets in
                v0 = min(end, burst + ms(float(rng.uniform(20, 40))))
                aspiration[burst:v0] = 0.25
        else:
            length = float(rng.uniform(45, 80) if c.kind == "fricative" else rng.uniform(35, 65))
            b = min(end, a + ms(length))
            if c.kind == "fricative":
                noise[a:b] = c.level
                noise_hz[a:b] = (c.noise_hz, c.noise_bw)
                voicing[a:b] = 0.15 if c.voiced else 0.0
            elif c.kind == "aspirate":
                aspiration[a:b] = c.level
            else:
                voicing[a:b] = c.level * (0.6 + 0.4 * stress)
            v0 = b
        formants[a:v0] = c.locus
    k = CONSONANTS.get(coda)
    v1 = end
    if k is not None:
        v1 = max(v0 + ms(40), end - ms(float(rng.uniform(40, 70))))
        if k.kind == "stop":
            closure = min(end, v1 + ms(30))
            noise[closure:end] = k.level * 0.6
            noise_hz[v1:end] = (k.noise_hz, k.noise_bw)
        elif k.kind == "fricative":
            noise[v1:end] = k.level
            noise_hz[v1:end] = (k.noise_hz, k.noise_bw)
            voicing[v1:end] = 0.15 if k.voiced else 0.0
        else:
            voicing[v1:end] = k.level * (0.6 + 0.4 * stress)
        formants[v1:end] = k.locus
    if v1 > v0:
        voicing[v0:v1] = level
        formants[v0:v1] = (f1, f2, f3)
        accents[v0:v1] = max(0.0, (stress - 0.7) / 0.3)


# ------------------------------------------------------------------------------------------ synthesis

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
    grid = np.arange(len(speech.voicing)) * _MS * rate / 1000.0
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


def utterance_speech(key: SlotKey, utterance_id: int, start_ms: float, end_ms: float, voice: Voice) -> Speech:
    """The plan of utterance `utterance_id` of the slot of `key`: what the renderer's mouth and the
    synthesiser both follow."""
    return plan_speech(_rng(key, _PLAN, utterance_id), start_ms, end_ms, voice)


def utterance_sound(key: SlotKey, utterance_id: int, speech: Speech, voice: Voice, rate: int = RATE) -> np.ndarray:
    """The dry (unreverberated) waveform of utterance `utterance_id`, RMS 0.1."""
    return synthesise(speech, voice, _rng(key, _SYNTHESIS, utterance_id), rate)


# ------------------------------------------------------------------------------------------ room


@dataclass(frozen=True)
class Placement:
    azimuth_deg: float  # + to the robot's left (microphones.py)
    elevation_deg: float
    distance_m: float


@dataclass(frozen=True)
class Room:
    size_m: tuple[float, float, float]
    camera_m: tuple[float, float, float]
    rt60_s: float
    snr_db: float
    speakers: tuple[Placement, ...]  # by side

    def source_m(self, side: int) -> np.ndarray:
        p = self.speakers[side]
        az, el = math.radians(p.azimuth_deg), math.radians(p.elevation_deg)
        direction = np.array([math.cos(az) * math.cos(el), math.sin(az) * math.cos(el), math.sin(el)])
        return np.asarray(self.camera_m) + p.distance_m * direction


def draw_room(key: SlotKey, speakers: Sequence[Speaker], hfov_deg: float = NAO_CAMERA_HFOV) -> Room:
    """The slot's room: RT60, the fan's SNR, and each speaker where the camera sees them (the bearing of
    their neck's column, the elevation of their mouth's row) at a drawn distance."""
    rng = _rng(key, _ROOM)
    rt60 = float(rng.uniform(0.25, 0.5))
    snr = float(rng.uniform(15, 25))
    placements = []
    for person in speakers:
        mouth_y = person.base_y - 50 * person.scale + 13 * person.scale  # render.py's head centre and mouth
        elevation = math.degrees(math.atan(((HEIGHT - 1) / 2.0 - mouth_y) / focal_px(WIDTH, hfov_deg)))
        placements.append(
            Placement(bearing_deg(person.base_x, WIDTH, hfov_deg), elevation, float(rng.uniform(1.5, 2.2)))
        )
    return Room(ROOM_M, CAMERA_M, rt60, snr, tuple(placements))


def room_responses(room: Room, positions: np.ndarray, rate: int = RATE) -> list[list[np.ndarray]]:
    """Impulse responses [source side][microphone] from each speaker to each microphone (positions [3, M]
    in the robot's frame), by pyroomacoustics' image-source model, starting at the emission (its
    fractional-delay filter's lead removed, so a sound reaches a microphone at distance / c)."""
    import pyroomacoustics as pra

    absorption, order = pra.inverse_sabine(room.rt60_s, list(room.size_m))
    shoebox = pra.ShoeBox(
        list(room.size_m), fs=rate, materials=pra.Material(absorption), max_order=min(order, MAX_ORDER)
    )
    for side in range(len(room.speakers)):
        shoebox.add_source(room.source_m(side))
    shoebox.add_microphone_array(np.asarray(room.camera_m)[:, None] + positions)
    shoebox.compute_rir()
    lead = pra.constants.get("frac_delay_length") // 2
    return [
        [np.asarray(shoebox.rir[m][s][lead:]) for m in range(positions.shape[1])] for s in range(len(room.speakers))
    ]


@dataclass(frozen=True)
class SlotSound:
    samples: np.ndarray  # float32 [channels, n], audio sample 0 at video time 0
    rate: int
    recording: dict  # what recording.json says: the array, the room, where each speaker stood


def slot_sound(
    key: SlotKey,
    speakers: Sequence[Speaker],
    utterances: Sequence[tuple[int, int, float, float]],
    duration_ms: float,
    microphones: str = "nao",
    hfov_deg: float = NAO_CAMERA_HFOV,
    rate: int = RATE,
) -> SlotSound:
    """The slot's sound track as the robot's microphones hear it: every utterance (utterance id, speaker's
    side, start_ms, end_ms) spoken by its speaker's voice at their place in the room, reverberated, with
    the fan's noise; `duration_ms` long. Speech is at -26 dBFS RMS (over the utterances, all channels)."""
    array = mic_array(microphones)
    room = draw_room(key, speakers, hfov_deg)
    responses = room_responses(room, array.positions, rate)
    voices = [speaker_voice(key, person.side) for person in speakers]
    n = int(round(duration_ms * rate / 1000.0))
    mix = np.zeros((array.channels, n), np.float32)
    speaking = np.zeros(n, bool)
    for utterance_id, side, start_ms, end_ms in utterances:
        speech = utterance_speech(key, utterance_id, start_ms, end_ms, voices[side])
        dry = utterance_sound(key, utterance_id, speech, voices[side], rate)
        a = int(round(start_ms * rate / 1000.0))
        speaking[a : a + dry.size] = True
        for m, response in enumerate(responses[side]):
            wet = fftconvolve(dry, response)[: max(0, n - a)]
            mix[m, a : a + wet.size] += wet
    power = float(np.mean(mix[:, speaking] ** 2)) if speaking.any() else 1.0
    # the fan: independent at each microphone (diffuse), white noise through a one-pole low-pass: a rumble
    # 15 dB stronger at 0 Hz than at 8 kHz
    white = _rng(key, _ROOM, 1).standard_normal((array.channels, n), dtype=np.float32)
    fan = lfilter(np.array([1.0], np.float32), np.array([1.0, -0.7], np.float32), white, axis=1).astype(np.float32)
    fan *= np.float32(math.sqrt(power / 10 ** (room.snr_db / 10) / float(np.mean(fan**2))))
    fan += mix
    fan *= np.float32(10 ** (-26 / 20) / math.sqrt(power))
    samples = np.clip(fan, -1.0, 1.0)
    recording = {
        "camera_hfov_deg": hfov_deg,
        "microphones": array.name,
        "microphone_positions_m": array.positions.round(4).tolist(),
        "mouth_backend": MOUTH_BACKEND,
        "rate": rate,
        "channels": array.channels,
        "duration_ms": float(duration_ms),
        "room_m": list(room.size_m),
        "camera_in_room_m": list(room.camera_m),
        "rt60_s": round(room.rt60_s, 3),
        "snr_db": round(room.snr_db, 2),
        "speakers": {
            person.name.rsplit("-", 1)[1]: {
                "azimuth_deg": round(p.azimuth_deg, 2),
                "elevation_deg": round(p.elevation_deg, 2),
                "distance_m": round(p.distance_m, 3),
            }
            for person, p in zip(speakers, room.speakers, strict=True)
        },
    }
    return SlotSound(samples, rate, recording)


# ------------------------------------------------------------------------------------------ files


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
