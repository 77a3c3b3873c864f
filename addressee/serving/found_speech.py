"""Who speaks when, found from a recording or a live microphone, for `python -m addressee.estimate` (no
utterance CSV) and `python -m addressee.speakers` (docs/speakers.md): the tracker built with the cues the
sound allows, a recording played into it (through `replay`), what it found written as an utterance CSV,
and the summary of how late and how well."""

from __future__ import annotations

import time
from functools import partial
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from addressee.evaluation.speech_scores import attribution, boundary_errors, detection_error, match, speaker_time
from addressee.files import atomic_write_bytes
from addressee.perception.audio.track import RATE
from addressee.perception.who_speaks.found import COLUMNS, FoundUtterance
from addressee.perception.who_speaks.plan import Plan, plan_cues, recording_sidecar
from addressee.perception.who_speaks.tracker import SpeechTracker
from addressee.serving.recording import FrameSource
from addressee.serving.replay import Feed, FrameShown, Sound, SoundHeard, StreamEnd, Turn, timeline
from addressee.serving.utterance import UtteranceEnd

#: The addressee written for found speech that no annotated utterance overlaps (a false alarm).
UNMATCHED = "UNMATCHED"


def speech_tracker(
    settings: dict, video: str | int, width: int, audio: Sound | None, parts: dict | None = None
) -> SpeechTracker:
    """The tracker for `video` (its recording.json, if any, names the microphones and the camera's field of
    view) with the cues its audio allows; refused in one line when the config asks for a cue it cannot
    have (no audio, a mono track with a direction, a geometry of another channel count)."""
    channels = 0 if audio is None else audio.channels
    sidecar = recording_sidecar(video)
    where = str(settings.get("audio") or video)
    plan: Plan = plan_cues(settings, channels, sidecar, where)  # without audio the mouths always run
    return SpeechTracker(settings, plan, width, RATE, parts)


def write_found(found: list[FoundUtterance], path: Path, labels: list[Turn] | None = None) -> int:
    """The named stretches as the utterance CSV preprocessing and `estimate` read (speaker, start_ms,
    end_ms) plus how sure and from which cue; with `labels` (an annotation), an `addressee` column too: the
    addressee of the annotated utterance each overlaps most (`UNMATCHED` where none does: preprocessing
    counts it as an unknown label). Returns how many stretches named nobody (left out)."""
    named = [u for u in found if u.speaker is not None and u.end_ms is not None]
    table = pd.DataFrame([u.row() for u in named], columns=list(COLUMNS))
    if labels is not None:
        best = match([(u.start_ms, float(u.end_ms or u.start_ms)) for u in named], _spans(labels))
        addressees = [UNMATCHED if i is None else labels[i].addressee or UNMATCHED for i in best]
        table.insert(3, "addressee", addressees)
    atomic_write_bytes(path, table.to_csv(index=False).encode())
    return len(found) - len(named)


def _spans(turns: list[Turn]) -> list[tuple[float, float]]:
    return [(t.start_ms, t.end_ms) for t in turns]


def label_turns(ended: list[UtteranceEnd], labels: list[Turn]) -> dict[int, int]:
    """Each streamed utterance → the annotated turn it overlaps most (any speaker: a wrongly named
    speaker is scored on the annotated utterance's addressee, through the wrong person's face)."""
    best = match([(u.start_ms, u.end_ms) for u in ended], _spans(labels))
    return {u.utterance: i for u, i in zip(ended, best, strict=True) if i is not None}


def _stats(values: list[float]) -> dict[str, float] | None:
    if not values:
        return None
    v = np.asarray(values, dtype=np.float64)
    return {"median": round(float(np.median(v)), 1), "mean": round(float(v.mean()), 1), "max": round(float(v.max()), 1)}


def speech_summary(
    tracker: SpeechTracker,
    labels: list[Turn] | None,
    ended: list[UtteranceEnd] | None = None,
    estimates: list | None = None,
) -> dict:
    """summary.json's `speech`: what was found with which cues, how late, and — with an annotation — how
    well (docs/speakers.md's definitions, addressee/evaluation/speech_scores.py)."""
    found = [u for u in tracker.found if u.end_ms is not None]
    named = [u for u in found if u.speaker is not None]
    plan = tracker.plan
    first: dict[int, float] = {}
    for e in estimates or []:
        first.setdefault(e.utterance, e.time_ms)
    starts = {u.utterance: u.start_ms for u in ended or []}
    out: dict = {
        "cues": plan.source,
        "voice_activity": plan.voice,
        "microphones": plan.microphones.name if plan.microphones is not None else None,
        "camera_hfov_deg": plan.hfov_deg,
        "stretches": len(found),
        "named": len(named),
        "handed_over": sum(u.handed_over for u in named),
        # every stretch nobody could be named for, with its times (ms): not only how many
        "unnamed": [[round(u.start_ms), round(u.end_ms or u.start_ms)] for u in found if u.speaker is None],
        "by_source": {s: sum(u.source == s for u in named) for s in sorted({u.source for u in named})},
        "latency_ms": {
            "voice_confirmed": _stats([u.onset_known_ms - u.start_ms for u in named if not u.handed_over]),
            "speaker_named": _stats([u.known_ms - u.start_ms for u in named if u.known_ms is not None]),
            "first_estimate": _stats([first[i] - starts[i] for i in first if i in starts]),
        },
        "timings_ms": {k: round(v, 3) for k, v in tracker.timings_ms().items()},
        "scores": None,
    }
    if labels:
        reference = _spans(labels)
        segments = [(u.start_ms, float(u.end_ms)) for u in found if u.end_ms is not None]
        truth = [(t.speaker, t.start_ms, t.end_ms) for t in labels]
        per_cue = {
            "sound": [u.sound[0] for u in found],
            "sight": [u.sight[0] for u in found],
            "both": [u.speaker for u in found],
        }
        out["scores"] = {
            **{k: round(v, 4) for k, v in detection_error(reference, segments).items()},
            **{k: round(v, 4) for k, v in boundary_errors(reference, segments).items()},
            "attribution": {
                cue: vars(attribution(truth, segments, sides))
                for cue, sides in per_cue.items()
                if cue == "both" or any(s is not None for s in sides)
            },
            "speaker_time": {
                k: round(v, 4)
                for k, v in speaker_time(
                    truth, [(u.speaker, u.start_ms, u.end_ms or u.start_ms) for u in found]
                ).items()
            },
            "annotated_utterances": len(labels),
        }
        if ended is not None:
            out["scores"]["annotated_utterances_streamed"] = len(set(label_turns(ended, labels).values()))
    return out


def found_lines(speech: dict) -> list[str]:
    """What a summary prints of `speech_summary`'s stretches: the turns taken over without a pause, the
    stretches named for nobody with their times, and with labels the speaker time."""
    lines = []
    if speech["handed_over"]:
        lines.append(f"  {speech['handed_over']} turn(s) taken over without a pause, split where the speaker changed")
    unnamed = speech["unnamed"]
    if unnamed:
        shown = ", ".join(f"{a / 1000:.1f}–{b / 1000:.1f} s" for a, b in unnamed[:8])
        lines.append(f"  named for nobody ({len(unnamed)}): {shown}" + (" …" if len(unnamed) > 8 else ""))
    if speech["scores"]:
        t = speech["scores"]["speaker_time"]
        lines.append(
            f"  speaker time: credited {t['credited']:.3f}, to the wrong person {t['misattributed']:.3f}, "
            f"to nobody {t['unnamed']:.3f}"
        )
    return lines


def find_in_recording(
    video: FrameSource, tracker: SpeechTracker, audio: Sound | None, poses, progress: bool = True
) -> dict:
    """A recording played into the tracker in time order (`replay.timeline`), the people posed, by
    `poses(frame number, image)`, only on the frames it looks at; returns what it took (frames, posed
    frames, seconds)."""
    feed = Feed(tracker=tracker)
    start = time.perf_counter()
    frames = 0
    end_ms = 0.0
    with tqdm(total=video.expected_frames, unit="frame", desc="speakers", disable=not progress) as bar:
        for event in timeline(video.unposed(), video.frame_ms, audio):
            if isinstance(event, SoundHeard):
                feed.sound(event.samples, event.time_ms)
            elif isinstance(event, FrameShown):
                feed.frame(event.image, event.time_ms, partial(poses, event.index, event.image))
                frames += 1
                bar.update(1)
            elif isinstance(event, StreamEnd):
                feed.end(event.time_ms)
                end_ms = event.time_ms
    seconds = time.perf_counter() - start
    return {
        "frames": frames,
        "posed_frames": feed.posed,
        "video_seconds": round(end_ms / 1000.0, 3),
        "seconds": round(seconds, 3),
        "real_time_factor": round(end_ms / 1000.0 / seconds, 3) if seconds else None,
        "pose_ms": round(1000.0 * feed.pose_seconds / feed.posed, 3) if feed.posed else None,
    }
