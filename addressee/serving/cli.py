"""`python -m addressee.estimate`: a trained model on a video file or a camera (method §13).

The recording is played into a `StreamingEstimator` frame by frame, as a robot would feed it, with who
speaks when from an utterance CSV, one speaker throughout, or — given neither — found by a speech tracker
from the recording's sound and the people's mouths (`speech`, docs/speakers.md), its sound heard beside
the frames as a microphone would; `replay` puts it all in one time order and feeds each its part. Out, in
the folder `out=`: `estimates.csv` (one row per window), `annotated.mp4`, `summary.json`, and with found
speech `utterances.csv` (what it found). The folder is written under a temporary name and renamed when
complete, so an interrupted or failed run never leaves one that looks finished.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterable
from pathlib import Path
from typing import cast

import cv2
import pandas as pd
import torch
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from addressee import grid
from addressee.errors import AddresseeError
from addressee.files import atomic_dir
from addressee.schemas import check
from addressee.serving.annotate import annotate
from addressee.serving.faults import describe, summarise
from addressee.serving.found_speech import found_lines, label_turns, speech_summary, speech_tracker, write_found
from addressee.serving.microphone import Microphone
from addressee.serving.recording import LEAD, Ahead, FrameSource, OpenPoseFolder, read_turns, score_estimates
from addressee.serving.replay import Feed, FrameShown, SoundHeard, StreamEnd, Turn, TurnEdge, open_audio, timeline
from addressee.serving.stream import StreamingEstimator
from addressee.serving.utterance import Estimate, UtteranceEnd, estimate_columns

OUTPUTS = ("estimates.csv", "annotated.mp4", "summary.json", "utterances.csv")


def check_output(out: Path) -> None:
    """`out` may be new, empty or an earlier estimate's folder (replaced); anything else is refused."""
    if out.exists() and (not out.is_dir() or any(p.name not in OUTPUTS for p in out.iterdir())):
        raise AddresseeError(out, "exists and is not an earlier output of this command; choose another out=")


def found_speech(cfg: DictConfig) -> bool:
    """Neither an utterance CSV nor one speaker: the stream finds who speaks when."""
    return cfg.utterances is None and cfg.speaker is None


def turns_from(cfg: DictConfig, duration_ms: float | None, path=None) -> tuple[list[Turn], dict[str, int]]:
    """Who speaks when: the utterance CSV's turns inside the video (`path`, default `utterances`), or
    `speaker` throughout (at most one of the two is set: the schema says so)."""
    if path is None and cfg.speaker is not None:
        return [Turn(cfg.speaker, 0.0, duration_ms if duration_ms is not None else float("inf"))], {}
    path = cfg.utterances if path is None else path
    speakers = {str(k): str(v) for k, v in cfg.speakers.items()}
    mapping = cast(dict[str, str], OmegaConf.to_container(cfg.addressee_map, resolve=True))
    turns, drops = read_turns(path, speakers, mapping)
    if not turns:
        raise AddresseeError(path, "holds no utterance")
    if duration_ms is None:
        return turns, drops
    late = [i for i, t in enumerate(turns) if t.start_ms >= duration_ms]
    if late:
        t = turns[late[0]]
        raise AddresseeError(
            path,
            f"{len(late)} utterance(s) start after the video's end ({duration_ms:.0f} ms), the first at "
            f"{t.start_ms:.0f} ms: is it the CSV of another video, or in other units?",
        )
    # as preprocessing: an utterance whose last 80 ms window the video does not reach is left out
    inside = [t for t in turns if grid.sample_ms(t.start_ms, grid.n_frames(t.start_ms, t.end_ms) - 1) < duration_ms]
    drops["outside the video"] = len(turns) - len(inside)
    return inside, drops


def estimate(cfg: DictConfig) -> dict:
    """The whole command: returns the summary (also written as summary.json)."""
    check("estimate", cfg)  # every key's type and range, and who speaks (addressee/schemas/serving.py)
    out = Path(cfg.out)
    check_output(out)
    if cfg.threads is not None:
        torch.set_num_threads(cfg.threads)
    clock = time.monotonic()  # a camera's frames and a live microphone's audio on one clock
    video = FrameSource(str(cfg.video), cfg.max_seconds, clock)
    poses = None
    if cfg.pose.source == "openpose":  # the schema asks for pose.dir with it
        poses = OpenPoseFolder(cfg.pose.dir, video.width, video.height, bool(cfg.pose.normalised))
    found = found_speech(cfg)
    turns, drops = turns_from(cfg, video.duration_ms) if not found else ([], {})
    labels = turns_from(cfg, video.duration_ms, cfg.labels)[0] if found and cfg.labels is not None else None
    mediapipe = OmegaConf.to_container(cfg.pose.mediapipe, resolve=True)
    ended: list[UtteranceEnd] = []
    audio, tracker = None, None
    if found:
        settings = cast(dict, OmegaConf.to_container(cfg.speech, resolve=True))
        audio = open_audio(settings, cfg.video, clock)
        tracker = speech_tracker(settings, cfg.video, video.width, audio)
    ahead = own = None  # the pipeline's worker poses with MediaPipe graphs of its own, the estimator (a frame
    # the worker did not pose) with its own, both made now: each tracks the frames of one thread in their order,
    # not in the order the two threads happen to reach them (docs/serving.md, "The pipeline")
    if cfg.pose.source == "mediapipe" and cfg.pipeline:
        from addressee.perception.vision.mediapipe import MediaPipePose

        ahead, own = MediaPipePose(**cast(dict, mediapipe)), MediaPipePose(**cast(dict, mediapipe))
    estimator = StreamingEstimator.from_run(
        cfg.run,
        tracking_uri=cfg.tracking_uri,
        backend=cfg.backend,
        **({"threads": cfg.threads} if cfg.backend == "onnxruntime" else {}),
        hop=cfg.hop,
        bridge=cfg.bridge,
        mediapipe=mediapipe,
        on_utterance=ended.append,
        **({"pose_source": own} if own is not None else {}),
    )
    feed = Feed(estimator, tracker)
    try:
        with atomic_dir(out) as tmp:
            summary = _play(cfg, feed, video, poses, (turns, drops, labels, audio), tmp, ended, ahead)
    finally:
        video.close()
        for graphs in (ahead, own):
            if graphs is not None:
                graphs.close()
        if isinstance(audio, Microphone):
            audio.close()
    print_summary(summary, out)
    return summary


def _play(cfg, feed: Feed, video: FrameSource, poses, given, tmp: Path, ended, ahead) -> dict:
    turns, drops, labels, audio = given
    estimator = feed.estimator
    assert estimator is not None  # estimate() builds the feed with one
    classes = estimator.classes
    writer = None
    if cfg.annotate:
        fourcc = cv2.VideoWriter_fourcc(*"mp4v")  # type: ignore[attr-defined]  # missing from OpenCV's stubs
        writer = cv2.VideoWriter(str(tmp / "annotated.mp4"), fourcc, video.fps, (video.width, video.height))
        if not writer.isOpened():
            raise AddresseeError(tmp / "annotated.mp4", "cannot be written: OpenCV has no MPEG-4 encoder here")
    try:
        estimates, turn_of, frames, seconds = _replay(cfg, feed, video, poses, turns, writer, audio, ahead)
    finally:
        if writer is not None:
            writer.release()
    table = pd.DataFrame([x.row() for x in estimates], columns=estimate_columns(classes))
    table.to_csv(tmp / "estimates.csv", index=False, float_format="%.6f")
    speech = None
    tracker = feed.tracker
    if tracker is not None:
        write_found(tracker.found, tmp / "utterances.csv")
        if labels is not None:  # each streamed utterance scored by the annotated one it overlaps most
            turn_of = label_turns(ended, labels)
        speech = speech_summary(tracker, labels, ended, estimates)
    scored = labels if labels is not None else turns
    given = (turns, drops, turn_of, ended, scored)
    summary = _summary(cfg, estimator, video, given, estimates, frames, seconds, found=tracker is not None)
    summary["faults"] = summarise(estimator.faults, tracker.faults if tracker is not None else [], estimates)
    if speech is not None:
        summary["speech"] = speech
    (tmp / "summary.json").write_text(json.dumps(summary, indent=2, allow_nan=True) + "\n")
    return summary


def repeatable(cfg, video: FrameSource) -> bool:
    """Whether the pipeline's loop decides which frames its worker poses (`repeatable`; null: for a file)."""
    return cfg.repeatable if cfg.repeatable is not None else not video.camera


def _replay(cfg, feed: Feed, video: FrameSource, poses, turns, writer, audio=None, ahead=None) -> tuple:
    """The recording played into the estimator in time order (`replay.timeline`), with who speaks when;
    returns the estimates, the turn each utterance replays, the frames played and the seconds it took."""
    estimator = feed.estimator
    assert estimator is not None  # estimate() builds the feed with one
    classes = estimator.classes
    turn_of: dict[int, int] = {}  # the estimator's utterance id → the turn it replays
    current: int | None = None  # the turn now speaking
    estimates: list[Estimate] = []
    latest: Estimate | None = None  # drawn on the frames: the last estimate that came with sound or a frame
    since = 0.0  # the sound's work since the frame before: part of the next frame's
    start = time.perf_counter()
    # the stages overlapped (pipeline=true): the next frames decoded, and posed, while this one is encoded
    lead = LEAD if repeatable(cfg, video) else None  # who decides which frames the worker poses: the loop, or it
    frames: Iterable[tuple] = Ahead(video, ahead, feed.needs_people, lead) if cfg.pipeline else video.unposed()
    played = 0
    with tqdm(total=video.expected_frames, unit="frame", desc="estimate", disable=not cfg.progress) as bar:
        for event in timeline(frames, video.frame_ms, audio, turns):
            if isinstance(event, TurnEdge):  # method §3.1: a given turn starts or ends
                i = event.turn
                if event.start:
                    estimates += estimator.speech(turns[i].speaker, event.time_ms, split=True)
                    assert estimator.speaking is not None  # speech(speaker) has just opened the utterance
                    turn_of[estimator.speaking.id], current = i, i
                elif current == i:  # the turn still speaking ends (not one another speaker cut short)
                    estimates += estimator.speech(None, event.time_ms)
                    current = None
            elif isinstance(event, SoundHeard):  # the sound heard before the next frame, as a microphone gives it
                began = time.perf_counter()
                new = feed.sound(event.samples, event.time_ms)
                since += time.perf_counter() - began
                estimates += new
                latest = new[-1] if new else latest
            elif isinstance(event, FrameShown):
                began = time.perf_counter()
                people = poses(event.index) if poses is not None else event.people
                new = feed.frame(event.image, event.time_ms, people)
                estimator.stages.frame_done(since + time.perf_counter() - began)
                since = 0.0
                estimates += new
                latest = new[-1] if new else latest
                if writer is not None:
                    shown = people if people is not None else estimator.frames[-1].people
                    speaker = estimator.speaking.speaker if estimator.speaking is not None else None
                    writer.write(annotate(event.image, shown, speaker, classes, latest))
                played += 1
                bar.update(1)
                if played % 25 == 0:
                    seconds = time.perf_counter() - start
                    bar.set_postfix_str(f"{event.time_ms / 1000.0 / seconds:.2f}× real time" if seconds else "")
            elif isinstance(event, StreamEnd):
                estimates += feed.end(event.time_ms)
    if isinstance(frames, Ahead):  # poses found ahead count as the estimator's own
        estimator.stages.done("pose", frames.pose_seconds, frames.posed)
    return estimates, turn_of, played, time.perf_counter() - start


def _summary(
    cfg, estimator: StreamingEstimator, video: FrameSource, given: tuple, estimates, frames, seconds, found: bool
) -> dict:
    """summary.json: what was played, how fast, what the stream counted, and the scores where the
    utterance CSV carries addressees (also as offline: only utterances with no lost frame)."""
    turns, drops, turn_of, ended, labelled = given
    classes = estimator.classes
    video_seconds = frames / video.fps
    scored = score_estimates(estimates, labelled, turn_of, classes, estimator.model.head_name)
    summary = {
        "run": str(cfg.run),
        "model": estimator.model.title,
        "video": str(cfg.video),
        "pose_source": cfg.pose.source,
        "frames": frames,
        "fps": video.fps,
        "video_seconds": round(video_seconds, 3),
        "seconds": round(seconds, 3),
        "real_time_factor": round(video_seconds / seconds, 3) if seconds else None,
        "threads": torch.get_num_threads(),
        "pipeline": ("repeatable" if repeatable(cfg, video) else "the worker decides") if cfg.pipeline else "off",
        "timings_ms": {k: round(v, 3) for k, v in estimator.timings_ms().items()},
        # the whole work of a frame on the loop's thread (poses found there, crop, encoding, decisions, and
        # the sound heard since the frame before: voice, direction, mouths), and each stage's calls
        "per_frame_ms": estimator.stages.frame_ms(),
        "stage_ms": estimator.stages.percentiles_ms(),
        "who_speaks": "found" if found else "given",
        "utterances": {"given": len(turns) + sum(drops.values()), "streamed": len(turns), "dropped": drops}
        if not found
        else {"found": estimator.stats["utterances"], "streamed": estimator.stats["utterances"], "dropped": {}},
        "stream": dict(estimator.stats),
        "windows_without_estimate": dict(estimator.missing),
        "scores": None,
        "scores_as_offline": None,
    }
    if scored is not None:
        summary["scores"] = {k: float(v) for k, v in scored[0].items()}
        # method §3.6, as offline: only utterances with no frame lacking the speaker's face or pose
        whole = {u.utterance for u in ended if u.lost_frames == 0}
        offline = score_estimates(estimates, labelled, turn_of, classes, estimator.model.head_name, whole)
        summary["scores_as_offline"] = {k: float(v) for k, v in offline[0].items()} if offline else None
        summary["utterances"]["with_lost_frames"] = sum(u.lost_frames > 0 for u in ended)
    return summary


def print_summary(summary: dict, out: Path) -> None:
    stream = summary["stream"]
    print(
        f"{summary['frames']} frames ({summary['video_seconds']:.1f} s of video) in {summary['seconds']:.1f} s: "
        f"{summary['real_time_factor']}× real time, {summary['threads']} thread(s)"
    )
    t, w = summary["timings_ms"], summary["per_frame_ms"]
    print(f"  per frame: pose {t['pose']:.1f} ms, encoding {t['encode']:.1f} ms; per decision {t['decide']:.2f} ms")
    if w is not None:
        p50, p95, top = w["p50"], w["p95"], w["max"]
        print(f"  a frame's whole work: median {p50:.1f} ms, 95th percentile {p95:.1f} ms, max {top:.1f} ms")
    missing = ", ".join(f"{k} {v}" for k, v in summary["windows_without_estimate"].items()) or "none"
    print(
        f"  {stream['utterances']} utterances, {stream['windows']} windows, {stream['estimates']} estimates "
        f"(without: {missing}; too short: {stream['too_short']}; bridged frames: {stream['bridged']})"
    )
    speech = summary.get("speech")
    if speech is not None:
        latency = speech["latency_ms"]["speaker_named"]
        print(
            f"  who speaks, found ({speech['cues'] or 'no cue'}): {speech['stretches']} stretches of speech, "
            f"{speech['named']} named" + (f", {latency['median']:.0f} ms after they began (median)" if latency else "")
        )
        if speech["scores"]:
            sc, who = speech["scores"], speech["scores"]["attribution"]
            print(
                f"  against labels: detection error {sc['detection_error_rate']:.3f}, "
                f"{sc['annotated_utterances_streamed']} of {sc['annotated_utterances']} utterances streamed; "
                f"who speaks: " + ", ".join(f"{cue} {a['accuracy']:.3f}" for cue, a in who.items())
            )
        for line in found_lines(speech):
            print(line)
    if summary["faults"]:
        print(f"  faults (summary.json lists each, with its windows): {describe(summary['faults'])}")
    dropped = {k: v for k, v in summary["utterances"]["dropped"].items() if v}
    if dropped:
        print(f"  utterances not streamed: {', '.join(f'{k} {v}' for k, v in dropped.items())}")
    for key, what in (("scores", "every estimated window"), ("scores_as_offline", "as offline, method §3.6")):
        scores = summary[key]
        if scores:
            print(
                f"  against the annotated addressees ({what}): accuracy {scores['test/sequence/acc']:.3f}, "
                f"weighted F1 sequences {scores['test/sequence/f1_weighted']:.3f}, "
                f"utterances {scores['test/utterance/f1_weighted']:.3f}, "
                f"first window {scores['test/first/f1_weighted']:.3f}"
            )
    print(f"  wrote {', '.join(p for p in OUTPUTS if (out / p).exists())} to {out}")
