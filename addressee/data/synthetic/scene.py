"""The scene of one synthetic slot: the room with its paintings, the two speakers and their traits."""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

WIDTH, HEIGHT = 640, 480  # the robot camera's image (method §2)
MARGIN = 40  # camera motion room around the visible window


@dataclass
class Speaker:
    name: str
    side: int  # 0 = person 1 (image left), 1 = person 2 (image right)
    base_x: float
    base_y: float  # neck height in pixels
    scale: float
    face_gain: float  # fraction of a gaze shift the face follows (some barely turn their face)
    focus: float  # probability that a fixation lands on the addressee
    gesture_rate: float
    body_gain: float
    skin: tuple[int, int, int]
    hair: tuple[int, int, int]
    shirt: tuple[int, int, int]


@dataclass
class Scene:
    background: np.ndarray  # [HEIGHT + 2M, WIDTH + 2M, 3], the camera looks at a window of it
    paintings: list[tuple[float, float]]  # (yaw, pitch) in radians, seen from the speakers
    light: float
    speakers: list[Speaker] = field(default_factory=list)


def _rgb(values: np.ndarray) -> tuple[int, int, int]:
    r, g, b = (int(v) for v in values)
    return r, g, b


def make_scene(rng: np.random.Generator, slot: str) -> Scene:
    bg = np.empty((HEIGHT + 2 * MARGIN, WIDTH + 2 * MARGIN, 3), np.uint8)
    wall = rng.integers(140, 215, 3)
    bg[:] = wall
    floor_y = int(HEIGHT * 0.72) + MARGIN
    bg[floor_y:] = (wall * rng.uniform(0.45, 0.65)).astype(np.uint8)
    paintings = []
    for _ in range(int(rng.integers(3, 6))):
        w, h = int(rng.integers(50, 110)), int(rng.integers(40, 80))
        x = int(rng.uniform(0.05, 0.95) * (WIDTH + 2 * MARGIN - w))
        y = int(rng.uniform(0.08, 0.30) * HEIGHT) + MARGIN
        cv2.rectangle(bg, (x - 4, y - 4), (x + w + 4, y + h + 4), (60, 40, 20), -1)
        bg[y : y + h, x : x + w] = rng.integers(30, 230, 3)
        for _ in range(3):
            c = tuple(int(v) for v in rng.integers(0, 255, 3))
            cv2.circle(bg, (x + int(rng.integers(0, w)), y + int(rng.integers(0, h))), int(rng.integers(5, 20)), c, -1)
        # Paintings hang on the side walls and behind the robot: some sit where the other person stands.
        paintings.append((float(rng.choice([-1, 1]) * rng.uniform(0.35, 1.3)), float(rng.uniform(0.1, 0.35))))
    speakers = []
    for side in (0, 1):
        speakers.append(
            Speaker(
                name=f"{slot}-person{side + 1}",
                side=side,
                base_x=(0.30 if side == 0 else 0.70) * WIDTH + rng.normal(0, 18),
                base_y=HEIGHT * 0.43 + rng.normal(0, 12),
                scale=float(rng.uniform(1.2, 1.45)),  # faces of 55–75 px, as at 1.5–2 m from Nao's camera
                face_gain=float(rng.uniform(0.4, 1.0)),
                focus=float(rng.uniform(0.5, 0.85)),
                gesture_rate=float(rng.uniform(0.05, 0.35)),
                body_gain=float(rng.uniform(0.15, 0.45)),
                skin=_rgb(rng.integers([90, 110, 150], [170, 190, 235])),
                hair=_rgb(rng.integers(10, 90, 3)),
                shirt=_rgb(rng.integers(20, 230, 3)),
            )
        )
    return Scene(bg, paintings, float(rng.uniform(0.75, 1.2)), speakers)
