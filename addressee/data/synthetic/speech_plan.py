"""What an utterance of the synthetic corpus says: a speaker's voice, and the syllables and per-millisecond
tracks (voicing, noise, formants, pitch) a formant synthesiser follows (docs/synthetic.md#sound).

- **Voice** (`Voice`): a pitch, a vocal-tract length (formant scale), breathiness, jitter, shimmer and a
  syllable rate; `sound.speaker_voice` draws one per speaker.
- **Speech plan** (`plan_speech`): syllables of about 120–300 ms that cover the utterance's span, each an
  optional consonant (fricative, stop, nasal or approximant), a vowel and sometimes a coda, with formant
  transitions, a pitch contour (declination, accents, a final fall or rise) and pauses between syllables
  shorter than 80 ms (a voice-activity detector that waits 100 ms of silence sees one stretch). Its
  amplitude envelope (`Speech.envelope`) is what opens the rendered speaker's mouth; `formants.synthesise`
  turns it into sound.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

TRACK_MS = 1.0  # the plan's tracks are sampled every millisecond


@dataclass(frozen=True)
class Voice:
    """A speaker's voice (`sound.speaker_voice` draws one per speaker of a slot)."""

    f0_hz: float  # mean pitch
    formant_scale: float  # vocal-tract length: every formant × this
    breathiness: float  # share of breath noise in the voiced source
    jitter: float  # relative period perturbation
    shimmer: float  # relative amplitude perturbation per period
    open_quotient: float  # the glottis's open share of each period (higher = softer, breathier)
    tempo: float  # syllable rate, syllables per second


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
        grid = self.start_ms + TRACK_MS * np.arange(len(self.voicing))
        value = np.interp(t_ms, grid, self.amplitude, left=0.0, right=0.0)
        return float(value) if np.ndim(value) == 0 else value


def _smooth(track: np.ndarray, width_ms: float, edge: Literal["constant", "edge"] = "constant") -> np.ndarray:
    """A raised-cosine moving average along the first axis; beyond the ends an amplitude is 0 (speech sets
    in and dies away) and a frequency is held (`edge="edge"`)."""
    n = max(1, int(round(width_ms / TRACK_MS)))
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
    T = int(round(span / TRACK_MS))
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
    ms = lambda t: int(round(t / TRACK_MS))  # noqa: E731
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
