"""A stream's frames encoded for a speaker: each frame once per side, and the frames an advance samples
together in one pass of the encoder.

The encoder's cost on a CPU is mostly reading its weights (the 2023 model's face linear: 342 MB in fp32,
docs/benchmarks.md), so a pass over several frames costs far less than a pass for each. Frames come
together when a speaker is named late: the utterance then starts where the speech did, a few hundred ms
back, and every frame since is sampled on the frame that names them.
"""

from __future__ import annotations

from collections.abc import Callable

from addressee.perception.vision.frame import speaker_frame
from addressee.serving.stages import Stages
from addressee.serving.utterance import Frame, OpenUtterance


def encode_frames(stages: Stages, frames: list[Frame], side: int) -> None:
    """Each frame's embedding for the speaker at `side`, or why there is none (`Frame.encoded[side]`), the
    embeddings in one pass of `stages`' encoder. A frame not posed yet is posed first."""
    cut = []
    for frame in frames:
        if frame.people is None:
            frame.people = stages.pose(frame.image)
        found = speaker_frame(frame.image, frame.people, side)
        if found.face is None or found.pose is None:
            frame.encoded[side] = (None, found.reason or "")
        else:
            cut.append((frame, found.face, found.pose))
    if cut:
        embeddings = stages.encode_many([face for _, face, _ in cut], [pose for _, _, pose in cut])
        for (frame, _, _), embedding in zip(cut, embeddings, strict=True):
            frame.encoded[side] = (embedding, "")


def unencoded(
    utterance: OpenUtterance, limit: int | None, horizon_ms: float, shown_at: Callable[[float], Frame | None]
) -> list[Frame]:
    """The frames `utterance` samples next, from its sample `taken` on, before `horizon_ms` and `limit`,
    that are not encoded for its speaker yet (each once; `shown_at`: the frame on screen at a time).
    Empty when fewer than two samples are due (a stream's usual push): nothing to encode together."""
    k = utterance.taken
    if not utterance.due(k + 1, limit, horizon_ms):
        return []
    frames: list[Frame] = []
    while utterance.due(k, limit, horizon_ms):
        frame = shown_at(utterance.grid_ms(k))
        if frame is not None and utterance.side not in frame.encoded and all(f is not frame for f in frames):
            frames.append(frame)
        k += 1
    return frames
