"""Who speaks, from sight, over time: how much each person's mouth moves (`mouth_opening` measures it
frame by frame).

- **Speaking score** (`speaking_score`): the mouth's motion over a stretch, the standard deviation of the
  openings found there; a mouth held open or shut scores 0, a talking one its range of motion.
- **Streaming** (`MouthMotion`): each side's recent openings, their score over any stretch (the same
  value as `speaking_score` on the same openings), and in the mouth-only mode (no audio) whether each
  person is speaking now, with hysteresis; `segments` is its offline form.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from addressee.errors import AddresseeError
from addressee.perception.vision.mouth_opening import BACKENDS

#: The speaking score (`speaking_score`) above which the mouth alone says "speaking", per backend.
#: pixels: measured on rendered synthetic frames (the mouth following the speech envelope), over 800 ms
#: windows a talker's score is ≥ 0.0128 in 95 % of them and a silent person's ≤ 0.0064 in 95 %.
#: facemesh: set from the geometry of speech (a talking mouth's lip gap moves over ≈ 0–8 % of the face's
#: height, a closed mouth's landmarks jitter by a few tenths of a percent); on five real talking heads
#: (benchmarks/calibrate_mouth.py, docs/speakers.md#the-mouth-cue-on-real-faces) the operating point with the
#: largest Youden J came out at 0.0101, so it stays.
SPEAKING_THRESHOLD = {"facemesh": 0.010, "pixels": 0.010}
#: The score under which one person's mouth, the only one in view while voice is active, is *still*: someone
#: out of view speaks (`who_speaks.cues.lone_speaker`). facemesh: the 1st percentile of the scores of real
#: talking heads' speaking windows (the same five clips: 0.0046; a real speaker's window is under it 1 % of
#: the time); pixels: 0.6 × its threshold, as before (95 % of the synthetic corpus's silent windows score
#: ≤ 0.0064). Scaled with `threshold` when that is set.
STILL_SCORE = {"facemesh": 0.0045, "pixels": 0.006}
#: Fewer valid openings than this in a stretch: no score (NaN).
MIN_FRAMES = 3


def speaking_score(openings: np.ndarray) -> float:
    """The mouth's motion over a stretch: the standard deviation of its openings [T] (NaN where none was
    found), NaN with fewer than `MIN_FRAMES` found. Order-free, so gaps and uneven frame times change
    nothing but the count. Above `SPEAKING_THRESHOLD[backend]`: speaking, by the mouth alone."""
    values = np.asarray(openings, dtype=np.float64).ravel()
    values = values[np.isfinite(values)]
    if len(values) < MIN_FRAMES:
        return float("nan")
    return float(values.std())


class MouthMotion:
    """Each side's recent mouth openings, streamed frame by frame: `push(side, time_ms, opening)` (NaN
    or None where no mouth was found), `score(side, start_ms, end_ms)` → (`speaking_score` of the
    openings at start_ms ≤ t ≤ end_ms, how many were found there), `forget(before_ms)`.

    Mouth-only mode (no audio): `speaking(side, time_ms)` says whether the person is speaking now, from the
    score over the last `window_ms`: it turns on at `threshold` (None: `SPEAKING_THRESHOLD[backend]`) and
    off under `off_ratio` × `threshold` (hysteresis: a mouth pausing between words keeps its turn), and
    off while the window holds too few openings to score. History older than `keep_ms` before the
    newest push is dropped on its own."""

    def __init__(
        self,
        window_ms: float = 800.0,
        threshold: float | None = None,
        off_ratio: float = 0.6,
        backend: str = "facemesh",
        keep_ms: float = 60_000.0,
    ):
        if backend not in BACKENDS:
            raise AddresseeError("speech.mouth.backend", f"is {backend!r}; expected facemesh or pixels")
        if not window_ms > 0:
            raise AddresseeError("speech.mouth.window_ms", f"is {window_ms!r}; expected a duration > 0")
        self.threshold = SPEAKING_THRESHOLD[backend] if threshold is None else float(threshold)
        if not self.threshold > 0 or not 0 < off_ratio <= 1:
            raise AddresseeError(
                "speech.mouth.threshold", f"is {self.threshold!r} (off_ratio {off_ratio!r}); expected > 0 (0–1]"
            )
        self.window_ms = float(window_ms)
        self.off_threshold = off_ratio * self.threshold
        self.still_threshold = STILL_SCORE[backend] * self.threshold / SPEAKING_THRESHOLD[backend]
        self.keep_ms = float(keep_ms)
        self._history: dict[str, deque[tuple[float, float]]] = {}
        self._on: dict[str, bool] = {}

    def push(self, side: str, time_ms: float, opening: float | None) -> None:
        history = self._history.setdefault(side, deque())
        history.append((float(time_ms), float("nan") if opening is None else float(opening)))
        while history and history[0][0] < float(time_ms) - self.keep_ms:
            history.popleft()

    def history(self, side: str) -> tuple[np.ndarray, np.ndarray]:
        """The side's kept (times ms [T], openings [T]), for plots."""
        pairs = np.array(list(self._history.get(side, ())), dtype=np.float64).reshape(-1, 2)
        return pairs[:, 0], pairs[:, 1]

    def openings(self, side: str, start_ms: float, end_ms: float) -> np.ndarray:
        """[T] the side's openings at start_ms ≤ t ≤ end_ms (NaN where none was found)."""
        return np.array([v for t, v in self._history.get(side, ()) if start_ms <= t <= end_ms], dtype=np.float64)

    def score(self, side: str, start_ms: float, end_ms: float) -> tuple[float, int]:
        values = self.openings(side, start_ms, end_ms)
        return speaking_score(values), int(np.isfinite(values).sum())

    def speaking(self, side: str, time_ms: float) -> bool:
        score, _ = self.score(side, float(time_ms) - self.window_ms, float(time_ms))
        on = self._on.get(side, False)
        if not np.isfinite(score):
            on = False
        elif on:
            on = score >= self.off_threshold
        else:
            on = score >= self.threshold
        self._on[side] = on
        return on

    def forget(self, before_ms: float) -> None:
        for history in self._history.values():
            while history and history[0][0] < before_ms:
                history.popleft()


def segments(
    times_ms: np.ndarray,
    openings: np.ndarray,
    window_ms: float = 800.0,
    threshold: float | None = None,
    off_ratio: float = 0.6,
    backend: str = "facemesh",
) -> list[tuple[float, float]]:
    """One person's speaking stretches `(start_ms, end_ms)` by the mouth alone, from their openings [T]
    (NaN: not found) at `times_ms` [T]: `MouthMotion.speaking` run over them, so the same turns as the
    stream's. Each turn is dated at its deciding window's middle (`window_ms` / 2 before the frame that
    decided it): the score crosses the threshold when about half the window is speech. A stretch still
    on at the end closes at the last frame."""
    times = np.asarray(times_ms, dtype=np.float64).ravel()
    values = np.asarray(openings, dtype=np.float64).ravel()
    if times.shape != values.shape:
        raise AddresseeError("mouth segments", f"has {len(times)} times but {len(values)} openings")
    motion = MouthMotion(window_ms, threshold, off_ratio, backend, keep_ms=2 * window_ms)
    out: list[tuple[float, float]] = []
    start: float | None = None
    for t, v in zip(times, values, strict=True):
        motion.push("one", t, v)
        on = motion.speaking("one", t)
        if on and start is None:
            start = max(float(t) - window_ms / 2, float(times[0]))
        elif not on and start is not None:
            out.append((start, max(float(t) - window_ms / 2, start)))
            start = None
    if start is not None:
        out.append((start, float(times[-1])))
    return out
