"""The direction a stretch of speech comes from, found with the robot's microphones (docs/speakers.md);
which person in the image stands nearest it is `who_speaks.bearings`.

Azimuths are the robot's (addressee.perception.audio.microphones): degrees in the horizontal plane, 0 straight
ahead along the camera's axis, positive to the robot's left, so the person on the image's left has the
larger azimuth. Two methods share one azimuth grid (1° steps) and one confidence scale:

- "srp": pyroomacoustics' SRP-PHAT, the steered response power of the phase-whitened spectra;
- "gcc-phat": each microphone pair's delay from its GCC-PHAT peak, turned into a far-field likelihood over
  the grid and summed over pairs (plain NumPy, a few times faster).

A linear array (a stereo pair) hears a source and its mirror image across the array's line alike; the
people stand in front of the camera, so its grid is the half-plane in front of the line.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from addressee.errors import AddresseeError
from addressee.perception.audio.microphones import MicArray
from addressee.perception.audio.track import RATE

METHODS = ("srp", "gcc-phat")
#: The config key that gives the microphones' geometry (named in the errors about it).
GEOMETRY = "speech.direction.microphones"
#: Metres per second in air at about 20 °C (the pyroomacoustics default).
SPEED_OF_SOUND = 343.0
#: The azimuth grid's step, degrees.
STEP_DEG = 1.0
#: Frames quieter than the stretch's loudest by more than this (dB), or below the absolute floor (mean
#: square of float samples in [-1, 1], -80 dBFS), carry no direction and are left out.
SILENCE_DB = 40.0
FLOOR = 1e-8
#: A linear array's broadside (the normal of its line that points ahead) may turn at most this far from
#: the camera's axis: beyond it, the front half-plane of the line no longer covers the camera's view.
MAX_BROADSIDE_DEG = 60.0


class DirectionFinder:
    """The direction of arrival of a stretch of sound recorded by `array` at `rate` Hz.

    `nfft`: the STFT's frame (hop nfft/2, Hann window); `freq_range`: the band searched, Hz (speech's
    energy, below the spatial aliasing of most robots' microphone spacing). `grid_deg` is the azimuth grid.
    """

    def __init__(
        self,
        array: MicArray,
        rate: int = RATE,
        method: str = "srp",
        nfft: int = 512,
        freq_range: tuple[float, float] = (300.0, 3500.0),
    ):
        if method not in METHODS:
            raise AddresseeError("speech.direction.method", f"is {method!r}; expected one of {', '.join(METHODS)}")
        if nfft < 16 or nfft % 2:
            raise AddresseeError("speech.direction.nfft", f"is {nfft}; expected an even number of samples ≥ 16")
        low, high = (float(f) for f in freq_range)
        if not 0.0 <= low < high <= rate / 2.0:
            raise AddresseeError(
                "speech.direction.freq_range", f"is {freq_range}; expected 0 ≤ low < high ≤ {rate / 2:g} Hz"
            )
        bins = np.arange(round(low / rate * nfft), round(high / rate * nfft))
        if len(bins) == 0:
            raise AddresseeError("speech.direction.freq_range", f"is {freq_range}: no frequency bin at nfft={nfft}")
        if array.channels < 2:
            raise AddresseeError(GEOMETRY, "has fewer than two microphones: a direction needs at least two")
        self.array, self.rate, self.method, self.nfft, self.freq_range = array, rate, method, nfft, (low, high)
        self._bins = bins
        self._omega = 2.0 * math.pi * bins * rate / nfft
        horizontal = array.positions[:2] - array.positions[:2].mean(axis=1, keepdims=True)  # [2, M]
        self.grid_deg, self.circular = _grid(horizontal, array.name)
        grid = np.radians(self.grid_deg)
        self._pairs = list(itertools.combinations(range(array.channels), 2))
        if method == "srp":
            import pyroomacoustics as pra  # only this method needs it (and its import takes a second)

            # pyroomacoustics measures azimuth from x toward y, as the robot's frame does: its grid is ours
            # in radians. A 2-D problem on the microphones' horizontal coordinates.
            self._srp = pra.doa.algorithms["SRP"](
                L=horizontal, fs=rate, nfft=nfft, c=SPEED_OF_SOUND, azimuth=grid, dim=2
            )
        else:
            directions = np.stack([np.cos(grid), np.sin(grid)])  # [2, G]
            resolution = 1.0 / (16.0 * rate)  # the delay search's step: 1/16 of a sample
            self._sigma = 0.5 / rate  # how far a pair's measured delay may stray: half a sample
            self._expected, self._lags, self._steer = [], [], []
            for i, j in self._pairs:
                gap = horizontal[:, i] - horizontal[:, j]
                self._expected.append(gap @ directions / SPEED_OF_SOUND)  # [G]: the delay τ_i − τ_j per azimuth
                longest = float(np.linalg.norm(gap)) / SPEED_OF_SOUND
                lags = np.arange(-longest, longest + resolution, resolution)
                self._lags.append(lags)
                self._steer.append(np.exp(-1j * lags[:, None] * self._omega[None, :]))  # [L, F]

    def azimuth(self, samples: np.ndarray, source: str = "audio") -> tuple[float, float]:
        """(azimuth_deg, strength) of `samples` [M, n] (float, one row per microphone).

        `strength` in [0, 1] is the phase agreement of the microphone pairs at that azimuth (the mean
        cosine of their PHAT-whitened cross-spectra against the delays it predicts): 1 for one clean plane
        wave, near 0 for diffuse noise or no single direction. A silent stretch gives (nan, 0.0).
        """
        power = self._power(samples, source)
        if power is None:
            return math.nan, 0.0
        best = int(np.argmax(power))
        return self._refine(power, best), float(np.clip(power[best], 0.0, 1.0))

    def spectrum(self, samples: np.ndarray, source: str = "audio") -> tuple[np.ndarray, np.ndarray]:
        """The azimuth grid (degrees) and the spatial power on it (the agreement `azimuth` takes the peak
        of; zeros for a silent stretch)."""
        power = self._power(samples, source)
        return self.grid_deg.copy(), np.zeros(len(self.grid_deg)) if power is None else power

    def _power(self, samples: np.ndarray, source: str) -> np.ndarray | None:
        spectra = self._spectra(samples, source)
        if spectra is None:
            return None
        if self.method == "srp":
            self._srp.locate_sources(spectra, freq_bins=self._bins)
            pairs = len(self._pairs)
            # pyroomacoustics' cost is 2·(mean cosine over pairs, bins and frames) + M/pairs (its DC term)
            return (np.asarray(self._srp.grid.values) - self.array.channels / pairs) / 2.0
        return self._gcc(spectra)

    def _spectra(self, samples: np.ndarray, source: str) -> np.ndarray | None:
        """The STFT [M, nfft/2 + 1, frames] of the frames that carry sound; None when none does."""
        samples = np.asarray(samples)
        if samples.ndim != 2:
            raise AddresseeError(source, f"has shape {samples.shape}; expected [channels, samples]")
        if samples.shape[0] == 1:
            raise AddresseeError(
                source, "is mono (1 channel): a direction of arrival needs the channels of two or more microphones"
            )
        self.array.check_channels(samples.shape[0], source)
        if not np.issubdtype(samples.dtype, np.number) or not np.isfinite(samples).all():
            raise AddresseeError(source, "has samples that are not finite numbers")
        samples = samples.astype(np.float64)
        if samples.shape[1] < self.nfft:
            samples = np.pad(samples, ((0, 0), (0, self.nfft - samples.shape[1])))
        frames = np.lib.stride_tricks.sliding_window_view(samples, self.nfft, axis=1)[:, :: self.nfft // 2]
        energy = (frames**2).mean(axis=(0, 2))  # [frames]
        loud = energy > max(FLOOR, float(energy.max()) * 10.0 ** (-SILENCE_DB / 10.0))
        if not loud.any():
            return None
        spectra = np.fft.rfft(frames[:, loud] * np.hanning(self.nfft + 1)[:-1], axis=2)  # [M, S, F]
        return spectra.transpose(0, 2, 1)

    def _gcc(self, spectra: np.ndarray) -> np.ndarray:
        """GCC-PHAT per pair → its delay and its peak's height → a Gaussian likelihood over the grid, summed."""
        band = spectra[:, self._bins, :]
        white = band / np.maximum(np.abs(band), 1e-12)
        likelihood = np.zeros(len(self.grid_deg))
        for (i, j), expected, lags, steer in zip(self._pairs, self._expected, self._lags, self._steer, strict=True):
            cross = (white[i] * np.conj(white[j])).mean(axis=1)  # [F]
            correlation = (steer @ cross).real / len(self._bins)  # [L]: mean cosine at each delay
            best = int(np.argmax(correlation))
            height = max(float(correlation[best]), 0.0)
            likelihood += height * np.exp(-0.5 * ((expected - lags[best]) / self._sigma) ** 2)
        return likelihood / len(self._pairs)

    def _refine(self, power: np.ndarray, best: int) -> float:
        """The peak's azimuth, refined between grid points by a parabola through it and its neighbours."""
        size = len(power)
        if self.circular:
            left, right = power[(best - 1) % size], power[(best + 1) % size]
        elif 0 < best < size - 1:
            left, right = power[best - 1], power[best + 1]
        else:
            return float(self.grid_deg[best])
        curve = left - 2.0 * power[best] + right
        shift = 0.0 if curve >= 0 else float(np.clip(0.5 * (left - right) / curve, -0.5, 0.5))
        return _wrap(float(self.grid_deg[best]) + shift * STEP_DEG)


def _grid(horizontal: np.ndarray, name: str) -> tuple[np.ndarray, bool]:
    """The azimuth grid (degrees, ascending) for microphones at `horizontal` [2, M] (centred), and whether
    it is the whole circle. A linear array's grid is the half-plane in front of its line."""
    _, singular, rows = np.linalg.svd(horizontal.T, full_matrices=False)
    if len(singular) > 1 and singular[1] > 0.02 * singular[0]:  # planar: front and back differ
        return np.arange(-180.0 + STEP_DEG, 180.0 + STEP_DEG / 2, STEP_DEG), True
    axis = rows[0]
    normal = np.array([-axis[1], axis[0]])
    if normal[0] < 0:
        normal = -normal
    broadside = math.degrees(math.atan2(normal[1], normal[0]))
    if abs(broadside) > MAX_BROADSIDE_DEG:
        raise AddresseeError(
            GEOMETRY,
            f"({name}) has its microphones on a line {90 - abs(broadside):.0f}° from the camera's axis: such a line "
            "cannot tell the people on the left from those on the right (turn it across the view)",
        )
    centre = round(broadside / STEP_DEG) * STEP_DEG
    return np.arange(centre - 90.0, centre + 90.0 + STEP_DEG / 2, STEP_DEG), False


def _wrap(degrees: float) -> float:
    """An angle in (-180, 180]."""
    wrapped = (degrees + 180.0) % 360.0 - 180.0
    return 180.0 if wrapped == -180.0 else wrapped


def angle_between(a_deg: float, b_deg: float) -> float:
    """The unsigned angle between two azimuths, degrees in [0, 180]."""
    return abs(_wrap(a_deg - b_deg))
