"""The gaze script: where each person's face, eyes, body and arms point, frame by frame (method §11).

The speaker mostly looks at the addressee but often at a painting or the other listener; the body turns
more slowly than the face; gestures point at the addressee or at a painting."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from addressee.data.synthetic.scene import Scene, Speaker


def _directions(speaker: Speaker) -> dict[str, tuple[float, float]]:
    """(yaw, pitch) of the robot and the other person as seen by `speaker`; yaw > 0 = toward image right."""
    toward_other = 1.0 if speaker.side == 0 else -1.0
    return {
        "ROBOT": (0.1 * toward_other, -0.6),  # in front of them, at the camera, and small: people look down
        "OTHER": (1.2 * toward_other, 0.0),
    }


@dataclass
class FaceState:
    yaw: float = 0.0
    pitch: float = 0.0
    body: float = 0.0


def script_utterance(
    rng: np.random.Generator, scene: Scene, speaker: Speaker, addressee: str, n: int, state: FaceState
) -> list[dict]:
    """Per-frame face yaw/pitch, eye direction, body yaw and arm pose for one utterance of n frames."""
    dirs = _directions(speaker)
    target_name = "OTHER" if addressee in ("LEFT", "RIGHT") else "ROBOT"
    frames = []
    fixation_left = 0
    target: tuple[float, float] | None = dirs[target_name]
    group_turn = 0
    gesture = rng.random() < speaker.gesture_rate
    gesture_dir = dirs[target_name][0] if rng.random() < 0.6 else scene.paintings[rng.integers(len(scene.paintings))][0]
    gesture_start = int(rng.integers(0, max(1, n - 3)))
    for i in range(n):
        if fixation_left <= 0:
            fixation_left = int(rng.integers(3, 14))
            r = rng.random()
            if addressee == "GROUP":  # the robot and the other person, in turn
                group_turn += 1
                target = dirs["ROBOT" if group_turn % 2 else "OTHER"] if r < speaker.focus else None
            else:
                # Vernissage's robot asks about paintings: people answering it often look at them.
                p_addr = speaker.focus * (0.8 if target_name == "ROBOT" else 1.0)
                target = dirs[target_name] if r < p_addr else None
            if target is None:
                if rng.random() < 0.75:
                    target = scene.paintings[rng.integers(len(scene.paintings))]
                else:
                    target = dirs["ROBOT" if target_name == "OTHER" else "OTHER"]
        fixation_left -= 1
        assert target is not None  # a fixation that found no addressee picked a painting or the other
        yaw_goal = speaker.face_gain * target[0]
        pitch_goal = 0.7 * target[1]
        state.yaw += 0.5 * (yaw_goal - state.yaw) + rng.normal(0, 0.04)
        state.pitch += 0.5 * (pitch_goal - state.pitch) + rng.normal(0, 0.03)
        state.body += 0.12 * (speaker.body_gain * dirs[target_name][0] - state.body) + rng.normal(0, 0.01)
        state.yaw = float(np.clip(state.yaw, -1.2, 1.2))
        eyes = np.clip(np.array([target[0] - state.yaw, target[1] - state.pitch]), -0.6, 0.6) / 0.6
        arm = 0.0
        if gesture and gesture_start <= i < gesture_start + 6:
            arm = float(np.sin(np.pi * (i - gesture_start + 1) / 7))
        frames.append(
            {
                "yaw": state.yaw,
                "pitch": state.pitch,
                "body": state.body,
                "eyes": eyes,
                "arm": arm,
                "arm_dir": gesture_dir,
            }
        )
    return frames


def listener_frame(rng: np.random.Generator, listener: Speaker, state: FaceState) -> dict:
    dirs = _directions(listener)
    goal = dirs["OTHER"] if rng.random() < 0.8 else dirs["ROBOT"]
    state.yaw += 0.3 * (listener.face_gain * goal[0] - state.yaw) + rng.normal(0, 0.03)
    state.pitch += 0.3 * (0.6 * goal[1] - state.pitch)
    state.body += 0.05 * (listener.body_gain * goal[0] - state.body)
    return {"yaw": state.yaw, "pitch": state.pitch, "body": state.body, "eyes": np.zeros(2), "arm": 0.0, "arm_dir": 0.0}
