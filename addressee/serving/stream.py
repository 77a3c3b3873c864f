"""Addressee estimation on a live stream (method §13): camera frames and who-speaks-when in, an estimate per
0.8 s window out, as soon as the window is complete.

    push(image, time_ms, people) ─ frame history ─┐
    speech(speaker)  ─ utterances (method §3.1) ────┴─ 80 ms grid (§3.2) ─ speaker_frame (§3.4–3.5)
        ─ FrameEncoder (once per frame) ─ last 10 embeddings ─ TemporalHead at a window's end ─ Estimate

Timing follows the offline preprocessing exactly, so that a recorded slot streamed frame by frame gives
the offline test's sequences: an utterance from `start` samples the frame *shown* at start + 40, + 120, …
ms (the latest frame pushed at or before that time), its length is rounded up to a multiple of 80 ms,
its windows are the §3.7 sequences (consecutive chunks of 10; a final overlapping or padded one), and
the answer so far is the §8 vote over its windows. A frame shown at time t is only known once a later
frame arrives, so each grid sample is taken at the first push after it: an estimate comes out at the
window's end, at most one camera frame late.

Live, a frame without the speaker's face or pose loses only its window (`reason`), not the utterance as
offline (§3.6); `bridge=k` holds the last good frame over gaps of up to k frames. Memory is bounded.

Who speaks can also be found from the stream itself (docs/speakers.md): a `SpeechTracker` hears the
sound and looks at the frames beside the estimator (both fed by `replay.Feed`), and its decisions come
to `push(..., found=)` and `speech_found`. A decision comes a few hundred ms after the speech began; the
utterance still starts there, as the frames of the tracker's lookback are kept (`keep_frames`).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence

import numpy as np
import torch

from addressee import grid
from addressee.data.store import FRAMES_PER_SEQUENCE
from addressee.errors import AddresseeError
from addressee.evaluation.vote import RunningVote
from addressee.grid import FRAME_MS
from addressee.models.loading import load_network
from addressee.models.protocol import Network
from addressee.perception.vision.frame import MISSING_POSE, SIDES
from addressee.perception.who_speaks.found import SpeechEvent
from addressee.serving.encoding import encode_frames, unencoded
from addressee.serving.faults import Faults
from addressee.serving.runtime import ExportedModel
from addressee.serving.stages import PoseSource, Stages
from addressee.serving.utterance import Estimate, Frame, OpenUtterance, UtteranceEnd, check_pose
from addressee.serving.windows import Windows

#: Two stream times closer than this (ms) are one: a frame pushed at a grid time is the one shown then.
SAME_MS = 1e-6


class StreamingEstimator:
    """Frames and who speaks → an `Estimate` per completed 0.8 s window (method §13).

        estimator = StreamingEstimator.from_run("outputs/runs/…")        # or runs:/<id>, models:/<name>/<v>
        estimator.speech("left")                                          # the left person starts talking
        for estimate in estimator.push(frame_bgr, time_ms, people):       # people: COCO-18 pixels, or None
            print(estimate.utterance_prediction)
        estimator.close()                                                  # the stream ended: last windows

    `hop`: frames between estimates (10, the paper's non-overlapping windows; k < 10: a sliding window,
    a new estimate every k frames over the last 10). `bridge`: frames without the speaker's face or pose
    that may be bridged by holding the last good frame (0: none; each lost window is reported).
    `pose_source`: what finds the people when `push` gets `people=None` (MediaPipe, built when first
    needed, unless given). `on_estimate`: called with each estimate, besides `push` returning it;
    `on_utterance`: called with an `UtteranceEnd` when an utterance's last window is out. `stages`: the
    pose, encoding and decision steps and their timings (`timings_ms`).
    Not thread-safe: push and speech from one thread.
    """

    def __init__(
        self,
        model: Network | ExportedModel,
        hop: int | None = None,
        bridge: int = 0,
        pose_source: PoseSource | None = None,
        on_estimate: Callable[[Estimate], None] | None = None,
        mediapipe: dict | None = None,
        on_utterance: Callable[[UtteranceEnd], None] | None = None,
    ):
        hop = FRAMES_PER_SEQUENCE if hop is None else int(hop)
        if not 1 <= hop <= FRAMES_PER_SEQUENCE:
            raise AddresseeError("hop", f"is {hop}; expected 1 to {FRAMES_PER_SEQUENCE} frames")
        if not 0 <= int(bridge) < FRAMES_PER_SEQUENCE:
            raise AddresseeError("bridge", f"is {bridge}; expected 0 to {FRAMES_PER_SEQUENCE - 1} frames")
        self.model, self.classes = model, model.classes
        self.hop, self.bridge = hop, int(bridge)
        self.on_estimate, self.on_utterance = on_estimate, on_utterance
        self.frames: deque[Frame] = deque()
        self.utterances: list[OpenUtterance] = []  # open, or closed with grid samples still to take
        self.speaking: OpenUtterance | None = None
        self.next_id = 0
        self.last_ms: float | None = None
        self.interval_ms = float(FRAME_MS)  # the camera's frame interval, as last seen
        counted = ("frames", "frames_out_of_order", "samples", "bridged", "utterances", "too_short", "windows")
        self.stats = dict.fromkeys((*counted, "estimates"), 0)
        self.last_end_ms = -math.inf  # the latest end of any utterance so far
        self.speech_events: list[SpeechEvent] = []  # what a speech tracker decided, in order
        # frames kept after they were needed, so that a speaker named late still starts where speech did
        self.keep_ms = 0.0
        self.faults = Faults()  # a stalled camera, a speaker out of view: logged, and listed in the summary
        self.stages = Stages(model, pose_source, mediapipe)
        self.windows = Windows(self.stages, self.classes, hop, self.stats)
        self.missing = self.windows.missing  # windows without an estimate, by reason

    @classmethod
    def from_run(cls, source, tracking_uri: str | None = None, backend: str = "torch", **options) -> StreamingEstimator:
        """Built from a run folder (`config.yaml` + `weights.pt`), `runs:/<run_id>` or
        `models:/<name>/<version>` (`backend="torch"`), or from an ONNX export folder
        (`python -m addressee.export`; `backend="onnxruntime"`, with `threads=` for its sessions).
        Other `options` as the constructor's."""
        if backend == "onnxruntime":
            return cls(ExportedModel(source, options.pop("threads", None)), **options)
        if backend != "torch":
            raise AddresseeError("backend", f"is {backend!r}; expected torch or onnxruntime")
        return cls(load_network(source, tracking_uri), **options)

    # ------------------------------------------------------------------------------------ the inputs
    def speech(
        self, speaker: str | None, time_ms: float | None = None, split: bool = False, backdate: bool = False
    ) -> list[Estimate]:
        """From `time_ms` (default: the last pushed frame's time) `speaker` talks ("left", "right"), or
        nobody (None). A pause under 80 ms does not end an utterance (method §3.1); another speaker does.
        `split`: a new utterance starts here even without a pause (an annotation says so). `backdate`: a
        start before the last pushed frame stays where it is, as far back as the frames kept go (a speech
        tracker's late decision), and no earlier than the last utterance's end."""
        if speaker is not None and speaker not in SIDES:
            raise AddresseeError("speaker", f"is {speaker!r}; expected one of {sorted(SIDES)} or None")
        now = self._backdated(time_ms) if backdate and speaker is not None else self._now(time_ms)
        current = self.speaking
        if current is not None and current.pause_ms is not None:
            if speaker is None:
                return []  # still silent
            if speaker != current.speaker or split or now - current.pause_ms >= FRAME_MS:
                self._end(current, current.pause_ms)  # the pause was an end
                current = None
        if current is not None:
            if speaker == current.speaker and not split:
                current.pause_ms = None  # a short pause, or no change: the utterance goes on
                return []
            if speaker is None:
                current.pause_ms = now
                return []
            self._end(current, now)  # another speaker, or a split
        if speaker is not None:
            self.speaking = OpenUtterance(self.next_id, speaker, now, vote=RunningVote(len(self.classes)))
            self.utterances.append(self.speaking)
            self.next_id += 1
            self.stats["utterances"] += 1
        return self._advance(None)

    def speech_found(self, events: Sequence[SpeechEvent]) -> list[Estimate]:
        """A speech tracker's decisions: each named speaker starts where the speech did (as far back as the
        frames kept go, `keep_frames`), a new utterance even without a pause; each end ends it. Returns
        the estimates they completed."""
        out: list[Estimate] = []
        for event in events:
            self.speech_events.append(event)
            out += self.speech(event.speaker, event.time_ms, split=event.speaker is not None, backdate=True)
        return out

    def keep_frames(self, lookback_ms: float) -> None:
        """Keep the frames of the last `lookback_ms` (a speech tracker's): a speaker named late starts there."""
        self.keep_ms = max(self.keep_ms, float(lookback_ms))

    def samples_between(self, start_ms: float, end_ms: float) -> bool:
        """Whether an open utterance samples a frame shown in [start_ms, end_ms) (`Feed.needs_people`)."""
        for utterance in list(self.utterances):
            limit = utterance.certain()
            k = max(utterance.taken, math.ceil((start_ms - utterance.grid_ms(0)) / FRAME_MS))
            if utterance.due(k, limit, end_ms) and start_ms <= utterance.grid_ms(k):
                return True
        return False

    def accepts(self, time_ms: float) -> bool:
        """Whether a frame at `time_ms` would be taken: it comes after the last one pushed."""
        return self.last_ms is None or float(time_ms) > self.last_ms

    def pose(self, image: np.ndarray) -> list[np.ndarray]:
        """Every person in a BGR frame, by the estimator's pose source (timed with its own)."""
        return self.stages.pose(image)

    def push(
        self,
        image: np.ndarray,
        time_ms: float,
        people: list[np.ndarray] | None = None,
        found: Sequence[SpeechEvent] = (),
    ) -> list[Estimate]:
        """One camera frame: BGR uint8 [H, W, 3] as OpenCV reads it, its time (ms, increasing) and every
        detected person's COCO-18 pose in pixels [18, 3] (any pose source), or None to run the configured
        one. `found`: a speech tracker's decisions on this frame (`speech_found`), applied once it is
        shown. Returns the estimates this frame completed (often none)."""
        if not isinstance(image, np.ndarray) or image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
            got = f"{image.dtype} {image.shape}" if isinstance(image, np.ndarray) else type(image).__name__
            raise AddresseeError("push", f"image must be a BGR uint8 array [H, W, 3], got {got}")
        if people is not None:
            people = [check_pose(p) for p in people]
        time_ms = float(time_ms)
        if not self.accepts(time_ms):
            self.stats["frames_out_of_order"] += 1  # a camera glitch must not stop the robot: counted, skipped
            return []
        self.faults.camera(self.last_ms, time_ms)
        if self.last_ms is not None:
            self.interval_ms = time_ms - self.last_ms
        self.stats["frames"] += 1
        out = self._advance(time_ms)  # the grid times before this frame: shown by earlier frames
        self.frames.append(Frame(time_ms, image.copy(), people))
        self.last_ms = time_ms
        out += self.speech_found(found)
        self._encode_ahead(self.frames[-1])
        self._forget()
        return out

    def close(self) -> list[Estimate]:
        """The stream ended: every utterance ends (at the last frame's end), its last windows come out."""
        out: list[Estimate] = []
        if self.speaking is not None:
            end = self.speaking.pause_ms if self.speaking.pause_ms is not None else self._stream_end()
            self._end(self.speaking, end)
        stream_end = self._stream_end()
        for utterance in self.utterances:  # grid times past the last frame's display were never filmed
            assert utterance.end_ms is not None  # only the speaking one was open, and it has just ended
            utterance.end_ms = min(
                utterance.end_ms, utterance.start_ms + FRAME_MS * grid.samples_before(utterance.start_ms, stream_end)
            )
        out += self._advance(math.inf)
        self.frames.clear()
        self.faults.close(stream_end)
        return out

    # ------------------------------------------------------------------------------------ the work
    def _now(self, time_ms: float | None) -> float:
        """A speech event's time; one before the last pushed frame counts as that frame's."""
        last = self.last_ms if self.last_ms is not None else -math.inf
        if time_ms is None:
            return last if self.last_ms is not None else 0.0
        return max(float(time_ms), last)

    def _backdated(self, time_ms: float | None) -> float:
        """A late-named start: kept where it was, within the frames still held and after the last
        utterance (which may have ended later than this start was heard), on a posed frame's phase."""
        if time_ms is None or self.last_ms is None:
            return self._now(time_ms)
        floor = self.frames[0].time_ms if self.frames else self.last_ms
        paused = self.speaking.pause_ms if self.speaking is not None else None
        bounds = (floor, self.last_end_ms, paused if paused is not None else -math.inf)
        start = max(float(time_ms), *bounds)
        # in the phase of the frames posed: when its first sample's frame was not posed and the one before
        # was (25 fps, looked at every other frame), back under a step, so naming needs no poses
        shown = self._shown_at(grid.sample_ms(start, 0))
        if shown is not None and shown.people is None:
            posed = [f.time_ms for f in self.frames if f.time_ms < shown.time_ms and f.people is not None]
            if posed and shown.time_ms - posed[-1] < FRAME_MS:
                start = max(posed[-1] - grid.HALF_MS, *bounds)
        return start

    def _stream_end(self) -> float:
        return (self.last_ms + self.interval_ms) if self.last_ms is not None else 0.0

    def _end(self, utterance: OpenUtterance, end_ms: float) -> None:
        utterance.end_ms, utterance.pause_ms = max(end_ms, utterance.start_ms), None
        self.last_end_ms = max(self.last_end_ms, utterance.end_ms)
        if self.speaking is utterance:
            self.speaking = None

    def _advance(self, before_ms: float | None) -> list[Estimate]:
        """Take every grid sample shown before `before_ms` (None: only what is already known), emit the
        windows they complete, and retire finished utterances."""
        out: list[Estimate] = []
        current = self.speaking
        if before_ms is not None and current is not None and current.pause_ms is not None:
            if before_ms - current.pause_ms >= FRAME_MS:  # method §3.1: a pause of 80 ms or more ends it
                self._end(current, current.pause_ms)
        horizon = before_ms if before_ms is not None else (self.last_ms if self.last_ms is not None else -math.inf)
        now = self.last_ms if before_ms is None or math.isinf(before_ms) else before_ms
        for utterance in list(self.utterances):
            limit = utterance.certain()
            self._encode_together(utterance, limit, horizon)
            while utterance.due(utterance.taken, limit, horizon):
                self._take(utterance, self._shown_at(utterance.grid_ms(utterance.taken)))
                out += self.windows.regular(utterance, now)
            if utterance.end_ms is not None and utterance.taken >= utterance.n_frames(utterance.end_ms):
                out += self.windows.final(utterance, now)
                self.utterances.remove(utterance)
                if self.on_utterance is not None:
                    self.on_utterance(
                        UtteranceEnd(utterance.id, utterance.speaker, utterance.start_ms, utterance.end_ms,
                                     utterance.taken, utterance.lost, utterance.windows)
                    )  # fmt: skip
        for estimate in out:
            if self.on_estimate is not None:
                self.on_estimate(estimate)
        return out

    def _shown_at(self, t_ms: float) -> Frame | None:
        """The frame on screen at `t_ms`: the latest pushed at or before it."""
        shown = None
        for frame in self.frames:
            if frame.time_ms <= t_ms + SAME_MS:
                shown = frame
            else:
                break
        return shown

    def _encode(self, frame: Frame, side: int) -> tuple[torch.Tensor | None, str]:
        """The frame's embedding for the speaker at `side` (computed once per frame and side)."""
        if side not in frame.encoded:
            encode_frames(self.stages, [frame], side)
        return frame.encoded[side]

    def _encode_together(self, utterance: OpenUtterance, limit: int | None, horizon: float) -> None:
        """The frames this advance samples for `utterance` and has not encoded, in one pass (encoding.py)."""
        if len(frames := unencoded(utterance, limit, horizon, self._shown_at)) > 1:
            encode_frames(self.stages, frames, utterance.side)

    def _encode_ahead(self, frame: Frame) -> None:
        """Encode a new frame at once when it will probably be sampled (an open utterance's next grid time
        falls before the next frame is due), so that the decision after a window's last frame is only
        the temporal part. A wrong guess costs nothing but time: sampling encodes what is missing."""
        for utterance in self.utterances:
            limit = utterance.certain()
            if limit is not None and utterance.taken >= limit:
                continue
            due = utterance.grid_ms(utterance.taken)
            if frame.time_ms <= due < frame.time_ms + self.interval_ms:
                self._encode(frame, utterance.side)

    def _take(self, utterance: OpenUtterance, frame: Frame | None) -> None:
        # no frame shown yet at this time (the utterance began before the stream): nobody was seen
        embedding, reason = self._encode(frame, utterance.side) if frame is not None else (None, MISSING_POSE)
        self.faults.view(utterance.id, utterance.speaker, utterance.grid_ms(utterance.taken), embedding is None, reason)
        self.stats["bridged"] += utterance.take(embedding, reason, self.bridge)
        self.stats["samples"] += 1

    def _forget(self) -> None:
        """Drop frames no open utterance can sample any more (all but the one shown at the earliest
        pending grid time, and those after it)."""
        pending = [u.grid_ms(u.taken) for u in self.utterances]
        oldest = min(pending) if pending else math.inf
        if self.keep_ms and self.last_ms is not None:
            oldest = min(oldest, self.last_ms - self.keep_ms)
        while len(self.frames) > 1 and self.frames[1].time_ms <= oldest + SAME_MS:
            self.frames.popleft()

    def timings_ms(self) -> dict[str, float]:
        """Mean milliseconds per pose estimation, per frame encoding and per decision (temporal part)."""
        return self.stages.timings_ms()
