"""Where the robot's microphones and camera are: the geometry that turns a sound's direction into a
person in the image (docs/speakers.md).

Coordinates are the robot's, in metres, with the camera at the origin: x ahead (the camera's optical
axis), y to the robot's left, z up. An azimuth is measured in that horizontal plane, in degrees, 0
straight ahead and positive to the robot's left, so a person on the image's left (the left speaker,
method §2) has a positive azimuth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from addressee.errors import AddresseeError

#: The NAO's top camera (its horizontal field of view, degrees), the Vernissage robot's.
NAO_CAMERA_HFOV = 60.97


@dataclass(frozen=True)
class MicArray:
    """A microphone array: its name and each microphone's position [3, M] in the robot's frame (metres),
    in the order of the audio's channels."""

    name: str
    positions: np.ndarray

    @property
    def channels(self) -> int:
        return int(self.positions.shape[1])

    def check_channels(self, channels: int, source: str) -> None:
        """One line naming `source` when its channel count does not fit the array."""
        if channels != self.channels:
            raise AddresseeError(
                source,
                f"has {channels} audio channel(s) but the microphone geometry {self.name!r} has {self.channels}: "
                "give the geometry of the microphones that recorded it (speech.direction.microphones)",
            )


#: Presets. `stereo`: a pair 15 cm apart across the camera, as a laptop or a webcam bar has.
#: `nao`: the NAO's four microphones, on top of it (front pair and rear pair; approximate positions after the
#: robot's public documentation, relative to its top camera: measure your own robot's).
PRESETS: dict[str, list[list[float]]] = {
    "stereo": [[0.0, 0.0], [0.075, -0.075], [0.0, 0.0]],
    "nao": [
        [0.0489 - 0.0539, 0.0489 - 0.0539, -0.0195 - 0.0539, -0.0195 - 0.0539],
        [0.0206, -0.0206, 0.0606, -0.0606],
        [0.0826 - 0.0679, 0.0826 - 0.0679, 0.0331 - 0.0679, 0.0331 - 0.0679],
    ],
}


def mic_array(microphones: str | list, source: str = "speech.direction.microphones") -> MicArray:
    """A preset's name, or explicit positions `[[x...], [y...], [z...]]` (or `[[x, y, z], ...]`, one row per
    microphone), checked: at least two microphones, finite, no two at the same place."""
    if isinstance(microphones, str):
        if microphones not in PRESETS:
            raise AddresseeError(source, f"is {microphones!r}; expected a preset ({', '.join(PRESETS)}) or positions")
        name, values = microphones, PRESETS[microphones]
    else:
        name, values = "custom", microphones
    try:
        positions = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise AddresseeError(source, "is not a list of microphone positions [[x, y, z], ...] in metres") from None
    if positions.ndim == 2 and positions.shape[1] == 3 and positions.shape[0] != 3:
        positions = positions.T  # one row per microphone
    if positions.ndim != 2 or positions.shape[0] not in (2, 3):
        raise AddresseeError(source, f"has shape {positions.shape}; expected [[x, y, z], ...], one per microphone")
    if positions.shape[0] == 2:  # a planar array: z = 0
        positions = np.vstack([positions, np.zeros(positions.shape[1])])
    if positions.shape[1] < 2:
        raise AddresseeError(source, "has fewer than two microphones: a direction needs at least two")
    if not np.isfinite(positions).all():
        raise AddresseeError(source, "has a position that is not a finite number")
    gaps = np.linalg.norm(positions[:, :, None] - positions[:, None, :], axis=0)
    gaps[np.diag_indices_from(gaps)] = np.inf
    if gaps.min() < 0.005:
        raise AddresseeError(source, f"has two microphones {gaps.min() * 1000:.1f} mm apart: at least 5 mm expected")
    if np.abs(positions).max() > 5.0:
        raise AddresseeError(source, "has a microphone more than 5 m from the camera: positions are in metres")
    horizontal = positions[:2] - positions[:2].mean(axis=1, keepdims=True)
    if np.linalg.norm(horizontal, axis=0).max() < 0.005:
        raise AddresseeError(source, "has its microphones stacked vertically: no horizontal direction can be found")
    return MicArray(name, positions)


def focal_px(width: int, hfov_deg: float) -> float:
    """The camera's focal length in pixels from its image width and horizontal field of view."""
    return (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)


def bearing_deg(x_px: float, width: int, hfov_deg: float) -> float:
    """The azimuth (degrees, + to the robot's left) of an image column: a pinhole camera along x."""
    return -math.degrees(math.atan((x_px - (width - 1) / 2.0) / focal_px(width, hfov_deg)))


def column_px(azimuth_deg: float, width: int, hfov_deg: float) -> float:
    """The image column at an azimuth (the inverse of `bearing_deg`)."""
    return (width - 1) / 2.0 - focal_px(width, hfov_deg) * math.tan(math.radians(azimuth_deg))
