"""The synthetic corpus's room: where the robot's microphones and the speakers are, and how sound travels
between them (docs/synthetic.md#sound).

A shoebox room (pyroomacoustics' image-source model, RT60 drawn 0.25–0.5 s) with the robot's
microphones at its camera and each speaker at their bearing in the image, 1.5–2.2 m away at mouth
height (`draw_room`); `room_responses` gives the impulse responses from each speaker to each microphone.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from addressee.data.synthetic.scene import HEIGHT, WIDTH, Speaker
from addressee.perception.audio.microphones import NAO_CAMERA_HFOV, bearing_deg, focal_px
from addressee.perception.audio.track import RATE

ROOM_M = (6.0, 5.0, 3.0)
CAMERA_M = (1.4, 2.5, 1.2)  # the robot's camera in the room, looking along +x (its left is +y)
MAX_ORDER = 25  # image-source reflections: the RIRs' measured T30 within 10 % of the drawn RT60, in ≈ 50 ms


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


def draw_room(rng: np.random.Generator, speakers: Sequence[Speaker], hfov_deg: float = NAO_CAMERA_HFOV) -> Room:
    """A slot's room, drawn from `rng`: RT60, the fan's SNR, and each speaker where the camera sees them
    (the bearing of their neck's column, the elevation of their mouth's row) at a drawn distance."""
    rt60 = float(rng.uniform(0.25, 0.5))
    snr = float(rng.uniform(15, 25))
    placements = []
    for person in speakers:
        mouth_y = person.base_y - 50 * person.scale + 13 * person.scale  # render.py's face centre and mouth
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
