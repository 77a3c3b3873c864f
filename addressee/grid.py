"""The 80 ms grid (method §3.1–3.2), in one place: an utterance's length is rounded up to a multiple of
80 ms, and its k-th frame is the one shown at the centre of its k-th 80 ms window, `start + 40 + 80 k`.
Preprocessing, the synthetic corpus, the streaming estimator and the estimate command all sample here."""

from __future__ import annotations

import math

import numpy as np

FRAME_MS = 80  # method §3.2: one frame every 80 ms (10 frames = one 0.8 s sequence)
HALF_MS = FRAME_MS // 2  # a sample sits at the centre of its window


def n_frames(start_ms: float, end_ms: float) -> int:
    """method §3.1: the frames of an utterance from `start_ms` to `end_ms`, its length rounded up to a
    multiple of 80 ms (the tolerance keeps float times that are whole multiples from gaining a frame)."""
    return max(0, math.ceil((end_ms - start_ms) / FRAME_MS - 1e-9))


def rounded_end(start_ms: int, end_ms: int) -> int:
    """The end of an utterance whose length is rounded up to a multiple of 80 ms."""
    return start_ms + FRAME_MS * n_frames(start_ms, end_ms)


def sample_ms(start_ms: float, k):
    """method §3.2: the time of the k-th frame (an int or an array of them), the centre of its window."""
    return start_ms + HALF_MS + FRAME_MS * k


def sample_times(start_ms: int, n: int) -> np.ndarray:
    """The times of an utterance's first `n` frames."""
    return sample_ms(start_ms, np.arange(n))


def samples_before(start_ms: float, end_ms: float) -> int:
    """How many frames of an utterance from `start_ms` are sampled before `end_ms`."""
    return max(0, math.ceil((end_ms - start_ms - HALF_MS) / FRAME_MS - 1e-9))


def window_bounds(first_ms: float, last_ms: float) -> tuple[float, float]:
    """The span of a window whose first and last samples are at these times."""
    return first_ms - HALF_MS, last_ms + HALF_MS
