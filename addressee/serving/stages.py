"""The three costly steps of a stream, each timed: finding the people in a frame (the pose source), encoding
a frame (the network's per-frame part) and deciding a window (its temporal part). The network's parts
(PyTorch) and an export's graphs (ONNX Runtime) are called alike; `StreamingEstimator` decides when."""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Iterable

import numpy as np
import torch

from addressee.data.store import FRAMES_PER_SEQUENCE
from addressee.models.protocol import Network
from addressee.models.split import split_network
from addressee.perception.vision.face import FACE_SIZE
from addressee.perception.vision.keypoints import N_KEYPOINTS
from addressee.serving.runtime import ExportedModel
from addressee.serving.utterance import check_pose

#: A pose source: a BGR frame → every person's COCO-18 pose in pixels [18, 3] (e.g. MediaPipePose).
PoseSource = Callable[[np.ndarray], list[np.ndarray]]
STAGES = ("pose", "encode", "decide")
#: The calls whose times the percentiles are taken over: the latest this many (about two hours of a stream
#: at 12.5 frames/s), so that a stream that runs for days keeps bounded memory.
TIMED_CALLS = 100_000


class Stages:
    """`pose(image)`, `encode_many(faces, poses)` and `decide(embeddings)` for `model`, with the seconds and calls
    each took (`seconds`, `counts`, `timings_ms`). `pose_source`: what finds the people (MediaPipe with
    the `mediapipe` settings, built when first needed, unless given)."""

    def __init__(
        self, model: Network | ExportedModel, pose_source: PoseSource | None = None, mediapipe: dict | None = None
    ):
        parts: tuple[Callable[..., torch.Tensor], ...] = (
            model.parts() if isinstance(model, ExportedModel) else split_network(model)
        )
        self.encoder, self.temporal = parts
        self.pose_source, self.mediapipe = pose_source, mediapipe or {}
        self.seconds = dict.fromkeys(STAGES, 0.0)
        self.counts = dict.fromkeys(STAGES, 0)
        # each call's ms, and each frame's whole work (`frame_done`), for the percentiles
        self.calls: dict[str, deque[float]] = {k: deque(maxlen=TIMED_CALLS) for k in (*STAGES, "frame")}
        self._warm_up()

    def _warm_up(self) -> None:
        """One dummy frame and window through both parts: PyTorch prepares its kernels on a first call
        (tens of ms), which must not delay the first real answer."""
        with torch.inference_mode():
            face = torch.zeros(1, FACE_SIZE, FACE_SIZE, 3, dtype=torch.uint8)
            embedding = self.encoder(face, torch.zeros(1, N_KEYPOINTS, 3))
            self.temporal(embedding.expand(FRAMES_PER_SEQUENCE, -1)[None])

    def pose(self, image: np.ndarray) -> list[np.ndarray]:
        """Every person in a BGR frame, COCO-18 in pixels."""
        if self.pose_source is None:
            from addressee.perception.vision.mediapipe import MediaPipePose

            self.pose_source = MediaPipePose(**self.mediapipe)
        start = time.perf_counter()
        people = [check_pose(p) for p in self.pose_source(image)]
        self.done("pose", time.perf_counter() - start)
        return people

    def encode_many(self, faces: list[np.ndarray], poses: list[np.ndarray]) -> list[torch.Tensor]:
        """Several frames' embeddings in one pass of the encoder (faces uint8 [50, 50, 3], poses [18, 3]):
        its weights are read once for all of them. Each frame counts as one call of the pass's mean time."""
        start = time.perf_counter()
        with torch.inference_mode():
            embeddings = self.encoder(torch.from_numpy(np.stack(faces)), torch.from_numpy(np.stack(poses)))
        share = (time.perf_counter() - start) / len(faces)
        for _ in faces:
            self.done("encode", share)
        return list(embeddings.unbind(0))

    def decide(self, embeddings: list[torch.Tensor]) -> np.ndarray:
        """A window's class probabilities from its frames' embeddings, in order."""
        start = time.perf_counter()
        with torch.inference_mode():
            log_probs = self.temporal(torch.stack(embeddings)[None])[0]
        probs = log_probs.float().exp().numpy()
        self.done("decide", time.perf_counter() - start)
        return probs

    def done(self, stage: str, seconds: float, calls: int = 1) -> None:
        """Count work on `stage`: this object's, or done elsewhere for the stream (poses found ahead)."""
        self.seconds[stage] += seconds
        self.counts[stage] += calls
        if calls == 1:  # (work counted in bulk, done elsewhere, has no per-call times)
            self.calls[stage].append(1000.0 * seconds)

    def timings_ms(self) -> dict[str, float]:
        """Mean milliseconds per pose estimation, per frame encoding and per decision (temporal part)."""
        return {k: 1000.0 * self.seconds[k] / self.counts[k] if self.counts[k] else float("nan") for k in STAGES}

    def frame_done(self, seconds: float) -> None:
        """A frame's whole work on the loop's thread, as the player of the stream measured it."""
        self.calls["frame"].append(1000.0 * seconds)

    def percentiles_ms(self) -> dict[str, dict[str, float] | None]:
        """Per stage, the median, 95th percentile and maximum of its calls' milliseconds (None: no call
        timed here)."""
        return {k: spread_ms(self.calls[k]) for k in STAGES}

    def frame_ms(self) -> dict[str, float] | None:
        """The same for a frame's whole work (`frame_done`)."""
        return spread_ms(self.calls["frame"])


def spread_ms(values: Iterable[float]) -> dict[str, float] | None:
    """The median, 95th percentile and maximum of some durations (ms), and how many; None for none."""
    v = np.asarray(list(values), dtype=np.float64)
    if not v.size:
        return None
    p50, p95 = np.percentile(v, [50, 95])
    return {"p50": round(float(p50), 2), "p95": round(float(p95), 2), "max": round(float(v.max()), 2), "n": len(v)}
