"""What a stream keeps and gives: an estimate per window (method §13), the end of an utterance, the
frames still to be sampled and each open utterance's state on the 80 ms grid (`addressee.grid`)."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np
import torch

from addressee import grid
from addressee.data.store import FRAMES_PER_SEQUENCE
from addressee.errors import AddresseeError
from addressee.evaluation.vote import RunningVote
from addressee.perception.vision.frame import SIDES
from addressee.perception.vision.keypoints import N_KEYPOINTS


def estimate_columns(classes: tuple[str, ...]) -> list[str]:
    """method §13: the columns of an estimate, in order (also `estimates.csv`'s)."""
    first = ["time_ms", "speaker", "utterance", "position", "window_start_ms", "window_end_ms", "prediction"]
    return first + [f"prob_{c}" for c in classes] + ["utterance_prediction", "reason"]


@dataclass(frozen=True)
class Estimate:
    """One window's answer (method §13). Without an estimate, `prediction` is empty, the probabilities NaN
    and `reason` says why (`missing face`, `missing pose`)."""

    time_ms: float  # stream time of the push that completed the window
    speaker: str  # "left" | "right" | "alone"
    utterance: int  # the stream's utterance counter, from 0
    position: int  # index of the window in its utterance, from 0
    window_start_ms: float
    window_end_ms: float
    prediction: str
    probs: dict[str, float]
    utterance_prediction: str  # the §8 vote over the utterance's windows so far ("" before any)
    reason: str = ""

    def row(self) -> dict[str, object]:
        values = {k: getattr(self, k) for k in estimate_columns(())[:-2]}
        values.update({f"prob_{c}": p for c, p in self.probs.items()})
        return {**values, "utterance_prediction": self.utterance_prediction, "reason": self.reason}


@dataclass(frozen=True)
class UtteranceEnd:
    """An utterance whose last window is out: its span, its grid frames and how many of them lacked the
    speaker's face or pose (method §3.6 would have dropped it offline for any)."""

    utterance: int
    speaker: str
    start_ms: float
    end_ms: float
    frames: int
    lost_frames: int
    windows: int


@dataclass
class Frame:
    """A pushed camera frame, kept until no open utterance can sample it any more."""

    time_ms: float
    image: np.ndarray
    people: list[np.ndarray] | None  # None: the pose source runs on it when first needed
    encoded: dict[int, tuple[torch.Tensor | None, str]] = field(default_factory=dict)  # side → (embedding, reason)


@dataclass
class OpenUtterance:
    id: int
    speaker: str
    start_ms: float
    end_ms: float | None = None  # known once the speech stopped (a pause ≥ 80 ms, another speaker, split)
    pause_ms: float | None = None  # speech(None) at this time; an end unless speech resumes within 80 ms
    taken: int = 0  # grid samples taken so far
    samples: deque = field(default_factory=lambda: deque(maxlen=FRAMES_PER_SEQUENCE))  # (time, embedding, reason)
    windows: int = 0
    last_end: int = 0  # frame count at the end of the last regular window
    vote: RunningVote | None = None
    held: torch.Tensor | None = None  # the last good embedding, for bridging
    gap: int = 0  # consecutive frames bridged so far
    lost: int = 0  # frames without the speaker's face or pose (bridged or not)

    @property
    def side(self) -> int:
        return SIDES[self.speaker]

    def grid_ms(self, k: int) -> float:
        """method §3.2: the k-th sample time, the centre of its 80 ms window."""
        return grid.sample_ms(self.start_ms, k)

    def n_frames(self, end_ms: float) -> int:
        """method §3.1: an utterance ending at `end_ms` has its length rounded up to a multiple of 80 ms."""
        return grid.n_frames(self.start_ms, end_ms)

    def take(self, embedding: torch.Tensor | None, reason: str, bridge: int) -> bool:
        """The next grid sample: the frame's embedding, or (None, why not). A lost frame is bridged by the
        last good one while fewer than `bridge` have been in a row; returns whether it was."""
        self.lost += embedding is None
        bridged = embedding is None and bridge > 0 and self.held is not None and self.gap < bridge
        if bridged:
            embedding, reason = self.held, ""
            self.gap += 1
        elif embedding is not None:
            self.held, self.gap = embedding, 0
        self.samples.append((self.grid_ms(self.taken), embedding, reason))
        self.taken += 1
        return bridged

    def estimate(
        self, times: list[float], now: float, prediction: str, probs: dict, classes: tuple[str, ...], reason: str
    ) -> Estimate:
        """The estimate of the utterance's next window (its samples at `times`), with the vote so far."""
        start_ms, end_ms = grid.window_bounds(min(times), max(times))
        vote = classes[self.vote.prediction] if self.vote is not None and self.vote.count else ""
        self.windows += 1
        return Estimate(now, self.speaker, self.id, self.windows - 1, start_ms, end_ms, prediction, probs, vote, reason)

    def due(self, k: int, limit: int | None, horizon_ms: float) -> bool:
        """Whether grid sample `k` is taken by an advance to `horizon_ms`: shown before it, and within
        `limit` (`certain()`) where that is known."""
        return (limit is None or k < limit) and self.grid_ms(k) < horizon_ms

    def certain(self) -> int | None:
        """How many grid samples surely belong to the utterance (None: every one so far)."""
        if self.end_ms is not None:
            return self.n_frames(self.end_ms)
        if self.pause_ms is not None:
            return self.n_frames(self.pause_ms)
        return None


def check_pose(pose) -> np.ndarray:
    pose = np.asarray(pose, dtype=np.float32)
    if pose.shape != (N_KEYPOINTS, 3):
        raise AddresseeError(
            "people", f"a person's pose has shape {pose.shape}; expected COCO-18 keypoints [{N_KEYPOINTS}, 3]"
        )
    return pose
