"""Cutting an utterance's frames into 10-frame sequences (method §3.7)."""

from __future__ import annotations

import numpy as np

from addressee.data.store import FRAMES_PER_SEQUENCE

MIN_FRAMES = 5  # a final chunk shorter than this is dropped


def sequence_frames(n_frames: int, length: int = FRAMES_PER_SEQUENCE, min_frames: int = MIN_FRAMES) -> list[np.ndarray]:
    """Frame indices of each sequence of an utterance with `n_frames` frames.

    Consecutive chunks of `length`; a final chunk of n < length frames is kept only if n ≥ `min_frames`:
    completed by starting it earlier when the utterance has ≥ `length` frames (it overlaps the previous
    chunk), padded backwards from the end when the utterance itself is shorter. The padding reflects
    like the reference (frames n−2, n−3, …, 0) and bounces back at the first frame if it must go on
    (only for n = 5, where the reference would read a frame of the previous utterance).
    """
    chunks = [np.arange(start, start + length) for start in range(0, n_frames - length + 1, length)]
    rest = n_frames % length
    if rest >= min_frames:
        if n_frames >= length:
            chunks.append(np.arange(n_frames - length, n_frames))
        else:
            period = 2 * (n_frames - 1) if n_frames > 1 else 1
            reflected = [
                (n_frames - 1) - abs(((n_frames - 1 + k) % period) - (n_frames - 1))
                for k in range(1, length - n_frames + 1)
            ]
            chunks.append(np.concatenate([np.arange(n_frames), np.array(reflected)]))
    return chunks


def append_sequences(
    out: dict[str, list],
    chunks: list[np.ndarray],
    faces: list[np.ndarray],
    poses: list[np.ndarray],
    times_ms: list[int] | np.ndarray,
    row: tuple,
    first_sequence: int,
) -> int:
    """Append an utterance's sequences to `out` ({"faces", "poses", "rows"}): per chunk its stacked
    frames, and one store row per frame, `(slot, speaker, utterance, sequence, position, frame,
    time_ms, addressee, flipped)` with `row = (slot, speaker, utterance, addressee)`. Returns the
    next free sequence id."""
    slot, speaker, utterance, addressee = row
    sequence = first_sequence
    for position, chunk in enumerate(chunks):
        out["faces"].append(np.stack([faces[i] for i in chunk]))
        out["poses"].append(np.stack([poses[i] for i in chunk]))
        for k, i in enumerate(chunk):
            out["rows"].append((slot, speaker, utterance, sequence, position, k, int(times_ms[i]), addressee, False))
        sequence += 1
    return sequence
