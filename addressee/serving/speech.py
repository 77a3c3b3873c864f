"""Speech found from a recording or a live microphone, for `python -m addressee.estimate` (no utterance
CSV) and `python -m addressee.speakers` (docs/speakers.md): the audio opened, the cues planned, and the
`SpeechTracker` fed in time order with the frames."""

from __future__ import annotations

import math
import queue
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from addressee.errors import AddresseeError
from addressee.evaluation.speech import attribution, boundary_errors, detection_error, match
from addressee.files import atomic_write_bytes
from addressee.grid import FRAME_MS
from addressee.perception.audio import RATE, Audio, read_audio
from addressee.perception.speakers import COLUMNS, FoundUtterance, Plan, SpeechTracker, plan_cues, recording_sidecar
from addressee.serving.recording import FrameSource, Turn
from addressee.serving.utterance import UtteranceEnd

#: The addressee written for found speech that no annotated utterance overlaps (a false alarm).
UNMATCHED = "UNMATCHED"
#: Audio goes to the tracker in blocks of this many ms (a multiple of both VADs' frames: 32 and 30 ms).
BLOCK_MS = 96


@dataclass
class AudioFile:
    """A file's audio, handed out in time order: `until(t)` gives the blocks that start before `t`."""

    audio: Audio
    position: int = 0

    @property
    def channels(self) -> int:
        return int(self.audio.samples.shape[0])

    def until(self, time_ms: float) -> Iterator[tuple[np.ndarray, float]]:
        block = BLOCK_MS * self.audio.rate // 1000
        n = self.audio.samples.shape[1]
        while self.position < n and 1000.0 * self.position / self.audio.rate < time_ms:
            chunk = self.audio.samples[:, self.position : self.position + block]
            yield chunk, 1000.0 * self.position / self.audio.rate
            self.position += chunk.shape[1]

    def rest(self) -> Iterator[tuple[np.ndarray, float]]:
        return self.until(float("inf"))


class Microphone:
    """A live microphone through `sounddevice` (PortAudio), at 16 kHz, every channel the device gives up
    to `channels`; its blocks are stamped on the clock that `clock_start` (time.monotonic()) began."""

    def __init__(self, device: int, channels: int | None, clock_start: float):
        try:
            import sounddevice
        except OSError as err:  # the package is there, the PortAudio library is not
            raise AddresseeError(
                f"mic:{device}", f"cannot be opened: {err} (install it: apt install libportaudio2)"
            ) from None
        try:
            info = sounddevice.query_devices(device, "input")
            self.channels = int(channels or info["max_input_channels"])
            self.queue: queue.Queue = queue.Queue()
            self.clock_start = clock_start
            self.stream = sounddevice.InputStream(
                device=device, channels=self.channels, samplerate=RATE, dtype="float32", callback=self._callback
            )
            self.stream.start()
        except (ValueError, sounddevice.PortAudioError) as err:
            raise AddresseeError(f"mic:{device}", f"cannot be opened ({err})") from None
        self.received = 0
        self.first_ms: float | None = None

    def _callback(self, data, frames, when, status) -> None:
        self.queue.put((time.monotonic() - self.clock_start - frames / RATE, data.T.copy()))

    def until(self, time_ms: float) -> Iterator[tuple[np.ndarray, float]]:
        """The blocks recorded so far: the first stamped by the clock, the rest by their sample count (a
        microphone's samples follow on; the clock's jitter must not tear the voice detector's stream)."""
        while True:
            try:
                t, data = self.queue.get_nowait()
            except queue.Empty:
                return
            if self.first_ms is None:
                self.first_ms = 1000.0 * t
            when = self.first_ms + 1000.0 * self.received / RATE
            self.received += data.shape[1]
            yield data, when

    def rest(self) -> Iterator[tuple[np.ndarray, float]]:
        return self.until(float("inf"))

    def close(self) -> None:
        self.stream.stop()
        self.stream.close()


def open_audio(settings: dict, video: str | int, clock_start: float | None = None) -> AudioFile | Microphone | None:
    """The audio that goes with `video`: `speech.audio` (a WAV, or mic:<index> live), else the video's own
    track; None when the video has none (the mouths alone then say who speaks)."""
    source = settings.get("audio")
    if isinstance(source, str) and source.startswith("mic:"):
        index = source[4:]
        if not index.isdigit():
            raise AddresseeError("speech.audio", f"is {source!r}; a microphone is mic:<device index>, e.g. mic:0")
        return Microphone(int(index), None, clock_start if clock_start is not None else time.monotonic())
    if source is not None:
        return AudioFile(read_audio(source))
    if isinstance(video, int) or str(video).isdigit():
        return None  # a camera: no audio unless a microphone is named
    from addressee.perception.audio import has_audio

    return AudioFile(read_audio(str(video))) if has_audio(str(video)) else None


def speech_tracker(settings: dict, video: str | int, width: int, audio, parts: dict | None = None) -> SpeechTracker:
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
    well (docs/speakers.md's definitions, addressee/evaluation/speech.py)."""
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
        "by_source": {s: sum(u.source == s for u in named) for s in sorted({u.source for u in named})},
        "latency_ms": {
            "voice_confirmed": _stats([u.onset_known_ms - u.start_ms for u in named]),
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
            "annotated_utterances": len(labels),
        }
        if ended is not None:
            out["scores"]["annotated_utterances_streamed"] = len(set(label_turns(ended, labels).values()))
    return out


def find_in_recording(video: FrameSource, tracker: SpeechTracker, audio, poses, progress: bool = True) -> dict:
    """A recording played into the tracker in time order (each frame after the sound heard up to it), the
    people posed only on the frames it asks for; returns what it took (frames, posed frames, seconds)."""
    total = video.frame_count if not video.camera else None
    if total is not None and video.max_seconds is not None:
        total = min(total, int(np.ceil(video.max_seconds * video.fps)))
    start = time.perf_counter()
    frames = posed = 0
    pose_seconds = 0.0
    end_ms, looked = 0.0, -math.inf
    with tqdm(total=total, unit="frame", desc="speakers", disable=not progress) as bar:
        for image, t, k in video:
            if audio is not None:
                for samples, when in audio.until(t):
                    tracker.push_audio(samples, when)
            if t - looked >= FRAME_MS - 1.0 and tracker.wants_frame():  # a frame per 80 ms, as the stream
                looked = t
                began = time.perf_counter()
                people = poses(k, image)
                pose_seconds += time.perf_counter() - began
                posed += 1
                tracker.push_frame(image, t, people)
            frames += 1
            end_ms = t + 1000.0 / video.fps
            bar.update(1)
    if audio is not None:
        for samples, when in audio.until(end_ms):
            tracker.push_audio(samples, when)
    tracker.close(end_ms)
    seconds = time.perf_counter() - start
    return {
        "frames": frames,
        "posed_frames": posed,
        "video_seconds": round(end_ms / 1000.0, 3),
        "seconds": round(seconds, 3),
        "real_time_factor": round(end_ms / 1000.0 / seconds, 3) if seconds else None,
        "pose_ms": round(1000.0 * pose_seconds / posed, 3) if posed else None,
    }
