"""A recording played into a `StreamingEstimator` as if it were live: its frames in time order, its poses
(OpenPose JSON, or none: the estimator's pose source runs), who speaks when (an utterance CSV, or one
speaker throughout), and the labels to score the estimates against when the CSV has them."""

from __future__ import annotations

import queue
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import NamedTuple, cast

import cv2
import numpy as np
import pandas as pd

from addressee.data.annotations import DEFAULT_MAPPING, Utterance, read_utterance_csv
from addressee.errors import AddresseeError
from addressee.evaluation.metrics import score
from addressee.labels import Labeling, encode
from addressee.perception.vision.frame import SIDES
from addressee.perception.vision.openpose import index_openpose, read_openpose_json
from addressee.serving.replay import GridThrottle, Turn
from addressee.serving.utterance import Estimate, check_pose

#: The frame rate taken for a camera that does not report one (OpenCV gives 0): most webcams' default.
CAMERA_FPS = 30.0


class FrameSource:
    """A video file or a camera (an integer index) → `(image BGR, time_ms, frame number)` in order.
    A file's frame k is at k / fps; a camera's frames at the wall-clock time they were read."""

    def __init__(self, video: str | int, max_seconds: float | None = None, clock_start: float | None = None):
        """`clock_start`: the time.monotonic() a camera's frame times count from (default: when reading
        starts); a live microphone stamps its audio on the same clock."""
        self.clock_start = clock_start
        self.camera = isinstance(video, int) or (isinstance(video, str) and video.isdigit())
        self.name = str(video)
        if not self.camera and not Path(str(video)).is_file():
            raise AddresseeError(str(video), "video file is missing")
        self.capture = cv2.VideoCapture(int(video) if self.camera else str(video))
        opened = self.capture.isOpened()
        self.fps = float(self.capture.get(cv2.CAP_PROP_FPS)) if opened else 0.0
        self.frame_count = int(self.capture.get(cv2.CAP_PROP_FRAME_COUNT)) if opened else 0
        self.width = int(self.capture.get(cv2.CAP_PROP_FRAME_WIDTH))
        self.height = int(self.capture.get(cv2.CAP_PROP_FRAME_HEIGHT))
        if self.camera and not opened:
            raise AddresseeError(f"camera {video}", "cannot be opened (no such device, or it is in use)")
        if not self.camera and (not opened or self.fps <= 0 or self.frame_count <= 0):
            raise AddresseeError(str(video), "is not a readable video (corrupt, empty or an unknown codec)")
        if self.camera and self.fps <= 0:
            self.fps = CAMERA_FPS
        self.max_seconds = max_seconds

    @property
    def duration_ms(self) -> float | None:
        return None if self.camera else 1000.0 * self.frame_count / self.fps

    @property
    def frame_ms(self) -> float:
        """The interval between two frames, ms."""
        return 1000.0 / self.fps

    @property
    def expected_frames(self) -> int | None:
        """How many frames a file will give (up to `max_seconds`); None for a camera."""
        if self.camera:
            return None
        if self.max_seconds is None:
            return self.frame_count
        return min(self.frame_count, int(np.ceil(self.max_seconds * self.fps)))

    def unposed(self) -> Iterator[tuple[np.ndarray, float, int, None]]:
        """The frames as `replay.timeline` takes them, nobody posed ahead: (image, time_ms, index, None)."""
        return ((image, t, k, None) for image, t, k in self)

    def __iter__(self) -> Iterator[tuple[np.ndarray, float, int]]:
        start = self.clock_start if self.clock_start is not None else time.monotonic()
        k = 0
        while True:
            ok, image = self.capture.read()
            if not ok:
                if not self.camera and k < self.frame_count:
                    raise AddresseeError(self.name, f"ends early: frame {k} of {self.frame_count} is unreadable")
                return
            t = 1000.0 * (time.monotonic() - start) if self.camera else 1000.0 * k / self.fps
            if self.max_seconds is not None and t >= 1000.0 * self.max_seconds:
                return
            yield image, t, k
            k += 1

    def close(self) -> None:
        self.capture.release()


class OpenPoseFolder:
    """The people of each frame from a folder of OpenPose JSON (`<name>_<frame>_keypoints.json`); a frame
    without a file has nobody in it (the estimator reports `missing pose`)."""

    def __init__(self, folder: str | Path, width: int, height: int, normalised: bool = False):
        self.index = index_openpose(folder)
        self.width, self.height, self.normalised = width, height, normalised

    def __call__(self, k: int) -> list[np.ndarray]:
        path = self.index.get(k)
        return [] if path is None else read_openpose_json(path, self.width, self.height, self.normalised)


def read_turns(
    path: str | Path, speakers: dict[str, str], mapping: dict[str, str] | None = None
) -> tuple[list[Turn], dict[str, int]]:
    """An utterance CSV as preprocessing reads it (`speaker,start_ms,end_ms[,addressee]`) → the turns in
    time order, the speakers mapped to sides by `speakers` (e.g. person1 → left), and the rows the
    annotation reader dropped (too short, unknown label). Without an addressee column nothing is scored."""
    path = Path(path)
    labelled = True
    if path.is_file():
        try:
            labelled = "addressee" in pd.read_csv(path, nrows=0).columns
        except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as err:
            raise AddresseeError(path, f"is not a readable CSV file ({err})") from None
    drops: dict[str, int]
    if labelled:
        utterances, drops = read_utterance_csv(path, {**DEFAULT_MAPPING, **(mapping or {})})
    else:  # no labels: every row is an utterance of unknown addressee
        table = pd.read_csv(path)
        missing = {"speaker", "start_ms", "end_ms"} - set(table.columns)
        if missing:
            raise AddresseeError(path, f"missing column(s) {', '.join(sorted(missing))}")
        utterances = [Utterance(str(r.speaker), int(r.start_ms), int(r.end_ms), "") for r in table.itertuples()]
        drops = {}
    turns = []
    for u in sorted(utterances, key=lambda u: (u.start_ms, u.speaker)):
        side = speakers.get(u.speaker, u.speaker)
        if side not in SIDES:
            raise AddresseeError(
                path, f"speaker {u.speaker!r} is not in `speakers` ({sorted(speakers)}) nor left/right"
            )
        turns.append(Turn(side, float(u.start_ms), float(u.end_ms), u.addressee or None))
    return turns, {k: int(v) for k, v in dict(drops).items() if not k.startswith("unknown label '")}


def score_estimates(
    estimates: list[Estimate],
    turns: list[Turn],
    turn_of: dict[int, int],
    classes: tuple[str, ...],
    labeling: str,
    utterances: set[int] | None = None,
) -> tuple[dict[str, float], pd.DataFrame] | None:
    """The estimates scored against the turns' addressees (method §8, the offline scoring code), or None when
    there are no labels. Windows without an estimate and addressees outside the task (GROUP for the
    3-class head) are left out; `utterances`: score only these."""
    rows = []
    for e in estimates:
        if utterances is not None and e.utterance not in utterances:
            continue
        turn = turns[turn_of[e.utterance]] if e.utterance in turn_of else None
        if e.reason or turn is None or turn.addressee is None:
            continue
        labels, kept = encode(np.array([turn.addressee]), cast(Labeling, labeling))  # the network's head name
        if not kept[0]:
            continue
        row = {
            "slot": "stream",
            "speaker": e.speaker,
            "utterance": e.utterance,
            "position": e.position,
            "label": classes[int(labels[0])],
            "prediction": e.prediction,
        }
        rows.append(row | {f"prob_{c}": e.probs[c] for c in classes})
    if not rows:
        return None
    table = pd.DataFrame(rows)
    return score(table, classes), table


#: How many frames ahead of the loop a repeatable pipeline's worker may pose (`Ahead`): 1 kept the two threads
#: waiting on each other, more makes the worker guess from older news (docs/benchmarks.md, "Serving").
LEAD = 2


class _Due(NamedTuple):
    """The worker's word that the next frame is decoded: its time (None: the stream has ended)."""

    time_ms: float | None


class Ahead:
    """The stages overlapped: a worker thread decodes the next frames and runs the pose source on those
    that `needed(time_ms)` says the stream will use (`replay.Feed.needs_people`; by default one per 80 ms
    grid step), while the main thread encodes and decides. Yields what `FrameSource` does, plus the people
    (None: not posed ahead; the estimator poses it if it samples it), as `replay.timeline` takes them.
    An error in the worker is raised in the main thread.

    With `lead` (frames), `needed` is asked on the main thread, for frame k + `lead` when frame k is asked
    for: after every frame before k has been handled and before frame k is. The frames posed ahead then
    depend on the stream alone, not on how fast either thread runs (with MediaPipe, whose tracking depends
    on the frames it saw, that makes the answers repeatable), and the worker poses at most `lead` frames
    ahead of the loop, waiting on it. With `lead=None` the worker asks `needed` itself as it reaches each
    frame, up to `depth` frames ahead: it never waits on the loop, and its answers depend on how far the
    loop has got."""

    def __init__(
        self,
        frames: FrameSource,
        pose_source=None,
        needed: Callable[[float], bool] | None = None,
        lead: int | None = LEAD,
        depth: int = 3,
    ):
        if needed is None:
            throttle = GridThrottle()
            needed = lambda time_ms: throttle.take(time_ms, lambda: True)  # noqa: E731
        if lead is not None and lead < 1:
            raise ValueError(f"lead must be at least 1 frame, not {lead}")
        self.frames, self.pose_source, self.needed, self.lead = frames, pose_source, needed, lead
        # worker → loop: frames (posed or not), None at the end, an error; with `lead`, also each frame's _Due
        self.out: queue.Queue = queue.Queue(maxsize=depth if lead is None else 0)
        self.verdicts: queue.Queue = queue.Queue()  # loop → worker (with `lead`): pose the next frame, or not
        self.stop = threading.Event()
        self.pose_seconds, self.posed = 0.0, 0
        work = self._ask_as_it_goes if lead is None else self._told
        self.thread = threading.Thread(target=work, name="decode-and-pose", daemon=True)

    def _posed(self, frame: tuple, wanted: bool) -> tuple:
        image, t, k = frame
        people = None
        if wanted and self.pose_source is not None:
            began = time.perf_counter()
            people = [check_pose(p) for p in self.pose_source(image)]
            self.pose_seconds += time.perf_counter() - began
            self.posed += 1
        return image, t, k, people

    def _ask_as_it_goes(self) -> None:
        try:
            for frame in self.frames:
                if not self._put(self._posed(frame, self.pose_source is not None and self.needed(frame[1]))):
                    return
            self._put(None)
        except BaseException as err:  # noqa: BLE001  # raised again in the main thread
            self._put(err)

    def _told(self) -> None:
        try:
            frames = iter(self.frames)
            decoded: deque = deque()

            def decode() -> None:  # one more frame, announced to the loop, which says whether to pose it
                if decoded and decoded[-1] is None:
                    return  # the end is decoded and announced once
                frame = next(frames, None)
                self.out.put(_Due(frame[1] if frame is not None else None))
                decoded.append(frame)

            for _ in range(cast(int, self.lead) + 1):
                decode()
            while (frame := decoded.popleft()) is not None:
                wanted = self._verdict()
                if wanted is None:
                    return  # the loop stopped reading
                self.out.put(self._posed(frame, wanted))
                decode()
        except BaseException as err:  # noqa: BLE001  # raised again in the main thread
            self.out.put(err)

    def _put(self, item) -> bool:
        """Hand `item` over, unless the main thread has stopped reading (then never block on it)."""
        while not self.stop.is_set():
            try:
                self.out.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def _verdict(self) -> bool | None:
        """The loop's answer for the next frame to pose, or None once it has stopped reading."""
        while not self.stop.is_set():
            try:
                return self.verdicts.get(timeout=0.1)
            except queue.Empty:
                continue
        return None

    def __iter__(self) -> Iterator[tuple[np.ndarray, float, int, list[np.ndarray] | None]]:
        self.thread.start()
        try:
            yield from (self._as_they_come() if self.lead is None else self._in_lockstep(self.lead))
        finally:
            self.stop.set()
            self.thread.join()

    def _as_they_come(self) -> Iterator[tuple]:
        while (item := self.out.get()) is not None:
            if isinstance(item, BaseException):
                raise item
            yield item

    def _in_lockstep(self, lead: int) -> Iterator[tuple]:
        ready: deque = deque()  # frames the worker handed over, not yet asked for
        announced, ended = 0, False  # frames decoded so far (each given a verdict), the stream's end seen

        def receive() -> None:
            nonlocal announced, ended
            item = self.out.get()
            if isinstance(item, BaseException):
                raise item
            if not isinstance(item, _Due):
                ready.append(item)
            elif item.time_ms is None:
                ended = True
            else:
                self.verdicts.put(self.pose_source is not None and self.needed(item.time_ms))
                announced += 1

        k = 0
        while True:  # frame k is asked for: every frame before it has been handled
            while not ended and announced <= k + lead:
                receive()
            while not ready and not (ended and announced == k):
                receive()
            if not ready:
                return
            yield ready.popleft()
            k += 1
