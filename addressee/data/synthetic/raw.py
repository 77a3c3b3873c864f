"""The synthetic corpus as a *recording*: per slot a lossless video with its sound track, OpenPose JSON
per frame and the addressee annotations in three formats — what `python -m addressee.preprocess` reads.

The frames are the ones `render_slot` renders for the direct path (12.5 fps: one frame per 80 ms
window; a pause shows the first frame of the utterance after it), so preprocessing this corpus must give
exactly the sequences of `synthetic_store` (a test checks it).

    <root>/slot00/naovideo.avi                      FFV1 (lossless; or MPEG-4), 640×480, 12.5 fps, and the
                                                    microphones' audio (16-bit PCM, 16 kHz, 4 channels)
    <root>/slot00/naovideo.wav                      the same audio: sample 0 at video time 0, as long as the video
    <root>/slot00/recording.json                    the microphones, the room, where each speaker stood
    <root>/slot00/openpose/naovideo_<frame:012d>_keypoints.json   COCO-18, pixels
    <root>/slot00/annotations_person{1,2}.xml       Vernissage-style 40 ms entries
    <root>/slot00/utterances.csv                    speaker,start_ms,end_ms,addressee
    <root>/slot00/annotations.eaf                   ELAN, one tier per speaker

The sound (`sound.py`) is left out with `sound=False` (`raw-synthetic --no-sound`).
"""

from __future__ import annotations

import json
import os
from fractions import Fraction
from pathlib import Path
from xml.sax.saxutils import escape

import cv2
import numpy as np
from tqdm import tqdm

from addressee.data.synthetic.audio_files import mux_audio, write_wav
from addressee.data.synthetic.corpus import SyntheticConfig, render_slot, slot_scene, sound_key
from addressee.data.synthetic.scene import HEIGHT, WIDTH
from addressee.data.synthetic.sound import MOUTH_BACKEND, slot_sound
from addressee.files import atomic_dir
from addressee.grid import FRAME_MS, HALF_MS
from addressee.labels import REFERENCE_NAMES
from addressee.perception.audio.microphones import NAO_CAMERA_HFOV

#: Video codecs the writer offers: FFV1 is lossless (preprocessing gives the direct path's sequences
#: exactly); MPEG-4 Part 2 is lossy, like a real robot's recordings, and decodes about 10× faster.
CODECS = {"ffv1": "FFV1", "mp4v": "mp4v"}

_TO_REFERENCE = {v: k for k, v in REFERENCE_NAMES.items()}  # ROBOT → NAO, as Vernissage writes it


def _speaker(name: str) -> str:
    return name.rsplit("-", 1)[1]  # "slot03-person1" → "person1"


def write_raw_slot(
    config: SyntheticConfig,
    index: int,
    slot_dir: Path,
    progress: tqdm | None = None,
    codec: str = "ffv1",
    sound: bool = True,
) -> list[tuple]:
    """Render slot `index` into `slot_dir` (written under a temporary name, renamed when complete)."""
    if codec not in CODECS:
        raise ValueError(f"codec {codec!r} is not one of {sorted(CODECS)}")
    with atomic_dir(slot_dir) as tmp:
        return _render_raw_slot(config, index, tmp, progress, codec, sound)


def _render_raw_slot(
    config: SyntheticConfig, index: int, tmp: Path, progress: tqdm | None, codec: str, sound: bool
) -> list[tuple]:
    (tmp / "openpose").mkdir()
    writer = _video(tmp / "naovideo.avi", codec)
    state = {"next": 0}
    utterances: dict[int, list] = {}
    sides: dict[int, int] = {}

    def on_frame(image, detections, speaker, addressee, utterance_id, frame, time_ms):
        k = (time_ms - HALF_MS) // FRAME_MS
        people = {
            "version": 1.3,
            "people": [{"pose_keypoints_2d": d.astype(float).ravel().tolist()} for d in detections],
        }
        text = json.dumps(people)
        writer.write(image, k + 1 - state["next"])  # held over the pause before it
        while state["next"] <= k:
            (tmp / "openpose" / f"naovideo_{state['next']:012d}_keypoints.json").write_text(text)
            state["next"] += 1
        entry = utterances.setdefault(utterance_id, [_speaker(speaker.name), time_ms - HALF_MS, 0, addressee])
        entry[2] = time_ms + HALF_MS
        sides[utterance_id] = speaker.side
        if progress is not None:
            progress.update(1)

    render_slot(config, index, on_frame=on_frame)
    writer.close()
    rows = [tuple(utterances[k]) for k in sorted(utterances)]
    _write_annotations(tmp, rows, end_ms=state["next"] * FRAME_MS)
    if sound:
        spoken = [(k, sides[k], utterances[k][1], utterances[k][2]) for k in sorted(utterances)]
        _write_sound(config, index, tmp, spoken, duration_ms=state["next"] * FRAME_MS)
    else:  # no microphones: the camera and the faces only
        silent = {"camera_hfov_deg": NAO_CAMERA_HFOV, "mouth_backend": MOUTH_BACKEND}
        (tmp / "recording.json").write_text(json.dumps(silent, indent=2) + "\n")
    return rows


def _video(path: Path, codec: str):
    """The slot's video writer: `write(image, windows)` a rendered frame and the 80 ms windows it fills."""
    return _Ffv1Video(path) if codec == "ffv1" else _OpenCvVideo(path, codec)


class _Ffv1Video:
    """FFV1 through PyAV: each rendered frame is encoded once, as a key frame, and its packet repeated for
    every window it is held over (the pauses), so that the frames decoded are those of encoding every
    window, in less than half the time. The pixels are stored as bgr0 (blue, green, red and a padding byte that
    FFV1 does not code), not as the bgra of OpenCV's FFV1 writer: the same frames decoded, 15–25 % less
    time to encode (docs/benchmarks.md, "Preprocessing")."""

    def __init__(self, path: Path):
        import av

        self.container = av.open(str(path), "w")
        self.stream = self.container.add_stream("ffv1", rate=Fraction(1000, FRAME_MS))
        self.stream.width, self.stream.height, self.stream.pix_fmt = WIDTH, HEIGHT, "bgr0"
        self.stream.codec_context.gop_size = 1  # every frame a key frame: one can be repeated as it is
        self.windows = 0

    def write(self, image_bgr: np.ndarray, windows: int) -> None:
        if windows < 1:  # a window already written
            return
        import av

        frame = av.VideoFrame.from_ndarray(image_bgr, format="bgr24").reformat(format="bgr0")
        frame.pts = self.windows
        (packet,) = self.stream.encode(frame)  # FFV1 hands each frame's packet over at once
        data, time_base = bytes(packet), packet.time_base
        self.container.mux(packet)
        for k in range(1, windows):
            again = av.Packet(data)
            again.pts = again.dts = self.windows + k
            if time_base is not None:
                again.time_base = time_base
            again.stream, again.is_keyframe = self.stream, True
            self.container.mux(again)
        self.windows += windows

    def close(self) -> None:
        for packet in self.stream.encode(None):
            self.container.mux(packet)
        self.container.close()


class _OpenCvVideo:
    """MPEG-4 through OpenCV, every window encoded, as a camera would (its frames refer to the ones before
    them, so a packet cannot stand in for another)."""

    def __init__(self, path: Path, codec: str):
        self.writer = cv2.VideoWriter(
            str(path),
            cv2.VideoWriter_fourcc(*CODECS[codec]),  # type: ignore[attr-defined]  # missing from OpenCV's stubs
            1000 / FRAME_MS,
            (WIDTH, HEIGHT),
        )
        if not self.writer.isOpened():
            raise RuntimeError(f"OpenCV cannot write {CODECS[codec]} video here")

    def write(self, image_bgr: np.ndarray, windows: int) -> None:
        for _ in range(windows):
            self.writer.write(image_bgr)

    def close(self) -> None:
        self.writer.release()


def _write_sound(config: SyntheticConfig, index: int, tmp: Path, spoken: list[tuple], duration_ms: int) -> None:
    """naovideo.wav, the same audio muxed into naovideo.avi (its video packets copied), and recording.json."""
    track = slot_sound(sound_key(config, index), slot_scene(config, index).speakers, spoken, duration_ms)
    write_wav(tmp / "naovideo.wav", track.samples, track.rate)
    muxed = tmp / ".naovideo.mux.avi"
    mux_audio(tmp / "naovideo.avi", track.samples, track.rate, muxed)
    os.replace(muxed, tmp / "naovideo.avi")
    (tmp / "recording.json").write_text(json.dumps(track.recording, indent=2) + "\n")


def _write_annotations(folder: Path, rows: list[tuple], end_ms: int) -> None:
    with open(folder / "utterances.csv", "w") as f:
        f.write("speaker,start_ms,end_ms,addressee\n")
        for speaker, start, end, addressee in rows:
            f.write(f"{speaker},{start},{end},{addressee}\n")
    for person in ("person1", "person2"):
        labels = np.full(end_ms // 40, "NOLABEL", dtype=object)
        for speaker, start, end, addressee in rows:
            if speaker == person:
                labels[start // 40 : end // 40] = _TO_REFERENCE[addressee]
        entries = "".join(
            f"<frame><timestamp>{i}</timestamp><milliseconds>{40 * i}</milliseconds>"
            f"<speech><utterance>{'' if a == 'NOLABEL' else 'synthetic'}</utterance>"
            f"<addressee>{escape(a)}</addressee></speech></frame>\n"
            for i, a in enumerate(labels)
        )
        (folder / f"annotations_{person}.xml").write_text(f"<annotations>\n{entries}</annotations>\n")
    from pympi.Elan import Eaf

    eaf = Eaf(author="addressee synthetic corpus")
    for person in ("person1", "person2"):
        eaf.add_tier(person)
    for speaker, start, end, addressee in rows:
        eaf.add_annotation(speaker, int(start), int(end), addressee)
    eaf.remove_tier("default")
    eaf.to_file(str(folder / "annotations.eaf"))


def write_raw_corpus(
    config: SyntheticConfig, root: str | Path, quiet: bool = False, codec: str = "ffv1", sound: bool = True
) -> Path:
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    with tqdm(desc="raw synthetic corpus", unit="frame", disable=quiet) as bar:
        for index in range(config.n_slots):
            write_raw_slot(config, index, root / f"slot{index:02d}", bar, codec, sound)
    return root
