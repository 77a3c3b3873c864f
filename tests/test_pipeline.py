"""The stages overlapped (`pipeline=true`, docs/serving.md#pipeline): the worker that decodes and poses
frames ahead poses the very frames the feed then uses — those the speech tracker looks at and those an
utterance samples — so the loop's thread seldom poses one itself and no frame is posed twice. At 25 fps
the tracker's 80 ms looks and an utterance's 80 ms grid can fall on alternate frames; the looks move
into the grid's phase, so one pose serves both."""

from __future__ import annotations

import threading
import time
from collections import Counter

import numpy as np
import pytest
from helpers import two_people
from test_abutting_turns import VOICE, tracker
from test_one_in_view import BLOCK, WIDTH

from addressee.models.loading import untrained_run
from addressee.serving import StreamingEstimator
from addressee.serving.recording import LEAD, Ahead
from addressee.serving.replay import Feed

CAMERA_MS = 40.0  # a 25 fps camera


def play(tmp_path, pipelined: bool, slow: str | None = None, lead: int | None = LEAD) -> tuple[Counter, Counter, list]:
    """Six seconds of a 25 fps camera and 80 ms blocks of sound through a feed; returns the poses per
    frame time, the poses per thread, and the estimates. `slow`: "worker" (its poses take 5 ms more) or
    "loop" (each frame's handling does), to change how far the worker gets ahead of the loop."""
    by_frame: Counter = Counter()
    by_thread: Counter = Counter()

    def pose(image):
        by_frame[int(image[0, 0, 0]) * CAMERA_MS] += 1
        by_thread[threading.current_thread().name] += 1
        if slow == "worker" and threading.current_thread() is not threading.main_thread():
            time.sleep(0.005)
        return two_people()

    run = untrained_run(tmp_path / "run", "pose", "three_class", image_size=26, seed=0)
    track = tracker()
    feed = Feed(StreamingEstimator.from_run(run, pose_source=pose), track)
    frames = [(np.full((96, WIDTH, 3), k % 250, np.uint8), k * CAMERA_MS, k) for k in range(150)]
    source = Ahead(frames, pose, feed.needs_people, lead) if pipelined else ((*f, None) for f in frames)
    out = []
    for image, t, k, people in source:
        track.script_time["t"] = t
        out += feed.frame(image, t, people)
        if slow == "loop":
            time.sleep(0.005)
        if k % 2 == 0:
            out += feed.sound(np.full(BLOCK, 0.2 if VOICE[0] <= t < VOICE[1] else 0.0, np.float32), t)
    out += feed.end(150 * CAMERA_MS)
    return by_frame, by_thread, out


@pytest.mark.parametrize("lead", [LEAD, None], ids=["the loop decides", "the worker decides"])
def test_the_worker_poses_the_frames_the_feed_uses_and_the_loop_seldom_poses(tmp_path, lead):
    by_frame, by_thread, estimates = play(tmp_path / "ahead", pipelined=True, lead=lead)
    alone_frames, _, alone_estimates = play(tmp_path / "loop", pipelined=False)
    assert max(by_frame.values()) == 1  # no frame posed twice
    used = set(alone_frames)  # without a worker, the loop poses exactly the frames it uses
    assert len(used) >= 50  # the tracker looks while voice may be on, the utterances sample
    loop = by_thread[threading.main_thread().name]
    assert loop <= 6 and by_thread["decode-and-pose"] >= len(used) - loop
    assert len(set(by_frame) - used) <= 6  # few frames posed ahead and not used
    assert [(e.speaker, e.window_start_ms, e.prediction) for e in estimates] == [
        (e.speaker, e.window_start_ms, e.prediction) for e in alone_estimates
    ]  # the same answers, with the work overlapped
    assert any(e.prediction for e in estimates)


def test_the_frames_posed_ahead_do_not_depend_on_how_fast_either_thread_runs(tmp_path):
    """The worker is told which frames to pose by the loop, at a fixed point of the stream (`Ahead`): a
    worker slower than the loop, or a loop slower than the worker, poses the same frames on the same
    threads, and the estimates are the same. So a pose source that tracks (MediaPipe) sees the same frames
    in the same order every run."""
    runs = [play(tmp_path / slow, pipelined=True, slow=slow) for slow in ("worker", "loop")]
    (frames, threads, estimates), (other_frames, other_threads, other_estimates) = runs
    assert frames == other_frames and threads == other_threads
    assert [(e.speaker, e.window_start_ms, e.prediction, e.probs) for e in estimates] == [
        (e.speaker, e.window_start_ms, e.prediction, e.probs) for e in other_estimates
    ]


def test_repeatable_by_default_for_a_file_not_for_a_camera():
    """`repeatable=null`: the loop decides which frames the worker poses for a file (outputs repeatable),
    the worker decides for a camera (its frames come when they come); true or false is taken as given."""
    from types import SimpleNamespace

    from addressee.serving.cli import repeatable

    file, camera = SimpleNamespace(camera=False), SimpleNamespace(camera=True)
    unset, on, off = (SimpleNamespace(repeatable=value) for value in (None, True, False))
    assert repeatable(unset, file) and not repeatable(unset, camera)
    assert repeatable(on, camera) and not repeatable(off, file)
