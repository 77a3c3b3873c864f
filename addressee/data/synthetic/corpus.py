"""The embedded synthetic corpus (method §11): Vernissage's structure, rendered, offline, from a seed.

Ten slots, each with two speakers standing left and right of a robot in a room with paintings
(`scene`). Each utterance has an addressee; the speaker's face, eyes and body follow a gaze script
(`gaze`) in which the addressee is the most likely but not the only target, with per-speaker
idiosyncrasies, the robot's camera motion that shifts and shakes the view, keypoint jitter and misses, blur and
lighting changes (`render`). The speaker's mouth opens and closes with their speech's envelope (`sound`,
which also synthesises what the robot hears for the raw-recording form).

Every rendered frame (a 640×480 image plus the keypoints of everyone detected) goes through the same
per-frame step as a recorded corpus, `perception.speaker_frame` (method §3.4–3.6), then `sequence_frames`
(§3.7) and the offline flip (§5). Nothing downstream sees the script. It is a test bed: its scores say
nothing about real people.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import cast

import numpy as np
import pandas as pd
from tqdm import tqdm

from addressee.data.augment import add_flipped
from addressee.data.sequences import append_sequences, sequence_frames
from addressee.data.store import FRAME_COLUMNS, SlotData, StoreWriter
from addressee.data.synthetic.gaze import FaceState, listener_frame, script_utterance
from addressee.data.synthetic.render import render_frame
from addressee.data.synthetic.scene import MARGIN, Scene, make_scene
from addressee.data.synthetic.sound import SlotKey, speaker_voice, utterance_speech
from addressee.data.synthetic.speech_plan import Speech
from addressee.errors import AddresseeError
from addressee.files import atomic_dir, atomic_write_bytes
from addressee.grid import FRAME_MS, sample_ms
from addressee.paths import cache_dir
from addressee.perception.vision.frame import MISSING_FACE, speaker_frame

GENERATOR_VERSION = 8  # bump when the generator's output changes: invalidates every cache
#: The seed of each slot's random stream. It stays at the version that last changed what the stream draws
#: (7), so that a change elsewhere (version 8: the mouth follows the speech) leaves every pose, gaze and
#: other pixel as it was.
STREAM_VERSION = 7
#: Sequences per slot before flipping at scale 1, ≈ the paper's 529 ROBOT / 645 LEFT+RIGHT over 10
#: slots (method §4), plus GROUP; inflated slightly for utterances later lost to missing faces (§3.6).
QUOTA = {"ROBOT": 55.0, "OTHER": 67.0, "GROUP": 16.0}


@dataclass(frozen=True)
class SyntheticConfig:
    seed: int = 0
    scale: float = 1.0  # 1.0 ≈ the paper's corpus (≈1,800 sequences after flipping)
    n_slots: int = 10
    swap_keypoints: bool = True  # method §5 project default; False = the reference's flip
    abutting: float = 0.0  # share of speaker changes with no pause between the two turns (docs/synthetic.md)

    def __post_init__(self) -> None:
        if not 0.0 <= self.abutting <= 1.0:
            raise AddresseeError("abutting", f"is {self.abutting}; expected a share from 0 to 1")

    def key(self) -> str:
        fields = asdict(self)
        if not self.abutting:  # left out at its default: the corpora made before it keep their keys
            del fields["abutting"]
        payload = json.dumps({**fields, "version": GENERATOR_VERSION}, sort_keys=True)
        return hashlib.sha1(payload.encode()).hexdigest()[:12]


# ------------------------------------------------------------------------------------------ one slot


def _plan_utterances(rng: np.random.Generator, scale: float) -> list[tuple[int, str, int]]:
    """(speaker side, addressee, n frames) until each class's quota of planned sequences is met."""
    quota = {k: v * scale for k, v in QUOTA.items()}
    planned = dict.fromkeys(quota, 0)
    plan = []
    while any(planned[k] < quota[k] for k in quota):
        open_classes = [k for k in quota if planned[k] < quota[k]]
        kind = open_classes[int(rng.integers(len(open_classes)))]
        side = int(rng.integers(2))
        # from under 0.8 s to several seconds; lognormal around ~1.2 s
        n = int(np.clip(np.round(rng.lognormal(np.log(13), 0.75)), 2, 90))
        addressee = {"ROBOT": "ROBOT", "GROUP": "GROUP", "OTHER": "RIGHT" if side == 0 else "LEFT"}[kind]
        plan.append((side, addressee, n))
        planned[kind] += len(sequence_frames(n))
    return plan


@dataclass
class SlotReport:
    utterances: int = 0
    dropped_short: int = 0  # < 5 frames: no sequence (method §3.7)
    dropped_missing_face: int = 0  # method §3.6
    dropped_missing_pose: int = 0
    frames_rendered: int = 0


OnFrame = Callable[..., None]


def render_slot(config: SyntheticConfig, index: int, progress: tqdm | None = None, on_frame: OnFrame | None = None):
    """Simulate, render and preprocess one slot; returns its SlotData (flipped copies added) and SlotReport.

    `on_frame(image_bgr, detections, speaker, addressee, utterance_id, frame_index, time_ms)` sees every
    rendered frame before preprocessing (figures, the raw-video corpus).
    """
    name = f"slot{index:02d}"
    rng, scene, plan = _slot_setup(config, index)
    key = sound_key(config, index)
    voices = [speaker_voice(key, side) for side in (0, 1)]
    report = SlotReport(utterances=len(plan))
    world = _World(scene)
    now_ms = 0
    out: dict[str, list] = {"faces": [], "poses": [], "rows": []}
    sequence_id = 0
    abut = np.random.default_rng(np.random.SeedSequence([config.seed, index, STREAM_VERSION, 1]))  # its own stream
    for utterance_id, (side, addressee, n) in enumerate(plan):
        # pauses, the robot's turns; utterances start on the 80 ms grid that the raw-video corpus
        # samples, and each frame stands for the centre of its 80 ms window
        pause = FRAME_MS * int(rng.integers(4, 32))
        if config.abutting and utterance_id and side != plan[utterance_id - 1][0] and abut.random() < config.abutting:
            pause = 0  # the other person takes over without a pause
        now_ms += pause
        times = [sample_ms(now_ms, i) for i in range(n)]
        speaker = scene.speakers[side]
        emit = None
        if on_frame is not None:

            def emit(i, image, detections, speaker=speaker, addressee=addressee, u=utterance_id, times=times):
                on_frame(image, detections, speaker, addressee, u, i, times[i])

        speech = utterance_speech(key, utterance_id, now_ms, now_ms + n * FRAME_MS, voices[side])
        frames, reason = world.utterance(rng, side, addressee, n, now_ms, emit, speech)
        report.frames_rendered += n
        chunks = sequence_frames(n)
        if not chunks:
            report.dropped_short += 1
        elif reason is not None:
            if reason == MISSING_FACE:
                report.dropped_missing_face += 1
            else:
                report.dropped_missing_pose += 1
        else:
            row = (name, speaker.name, utterance_id, addressee)
            faces, poses = [f.face for f in frames], [f.pose for f in frames]
            sequence_id = append_sequences(out, chunks, faces, poses, times, row, sequence_id)
        now_ms += n * FRAME_MS
        if progress is not None:
            progress.update(n)
    table = pd.DataFrame(out["rows"], columns=list(FRAME_COLUMNS)).astype(FRAME_COLUMNS)
    slot = SlotData(name, np.concatenate(out["faces"]), np.concatenate(out["poses"]), table)
    return add_flipped(slot, config.swap_keypoints), report


class _World:
    """What carries over from one utterance to the next in a slot: the people's face states and the
    robot's camera, which drifts and shakes."""

    def __init__(self, scene: Scene):
        self.scene = scene
        self.states = [FaceState(), FaceState()]
        self.camera = np.zeros(2)
        self.drift = np.zeros(2)

    def utterance(self, rng: np.random.Generator, side: int, addressee: str, n: int, now_ms: int, emit, speech: Speech):
        """Render the utterance's n frames and cut each one (`speaker_frame`); returns the speaker frames
        and the first drop reason (None when every frame has the speaker's face and pose). Every frame is
        rendered even after a drop: the utterance is lost (method §3.6), but its frames are part of the
        recording. The speaker's mouth opens as far as `speech`'s envelope at the frame's time."""
        scene = self.scene
        speaker, listener = scene.speakers[side], scene.speakers[1 - side]
        script = script_utterance(rng, scene, speaker, addressee, n, self.states[side])
        blur = int(rng.choice([0, 0, 0, 0, 3, 5]))
        frames, reason = [], None
        for i in range(n):
            self.drift = 0.9 * self.drift + rng.normal(0, 1.2, 2)  # the robot's camera moves
            self.camera = np.clip(self.camera + self.drift * 0.3, -MARGIN + 4, MARGIN - 4) + rng.normal(0, 1.0, 2)
            per_person: list[dict | None] = [None, None]
            per_person[side] = script[i]
            per_person[1 - side] = listener_frame(rng, listener, self.states[1 - side])
            talk = [0.0, 0.0]  # the listener's mouth stays closed
            rng.random()  # the mouth's draw before version 8, kept: the slot's stream is unchanged
            talk[side] = speech.envelope(sample_ms(now_ms, i))
            light = scene.light * (1 + 0.08 * np.sin(now_ms / 3000.0)) + rng.normal(0, 0.02)
            # both set just above
            image, detections = render_frame(scene, cast(list[dict], per_person), self.camera, blur, light, rng, talk)
            if emit is not None:
                emit(i, image, detections)
            if reason is None:
                frame = speaker_frame(image, detections, side)
                reason = frame.reason
                frames.append(frame)
        return frames, reason


def expected_frames(config: SyntheticConfig) -> int:
    return sum(n for i in range(config.n_slots) for _, _, n in _slot_setup(config, i)[2])


def sound_key(config: SyntheticConfig, index: int) -> SlotKey:
    """What slot `index`'s voices, speech and room are seeded from (`sound`'s own generators, never the
    slot's stream)."""
    return (config.seed, index, GENERATOR_VERSION)


def slot_scene(config: SyntheticConfig, index: int) -> Scene:
    """Slot `index`'s scene (its room and speakers), as `render_slot` draws it."""
    return _slot_setup(config, index)[1]


def _slot_setup(config: SyntheticConfig, index: int) -> tuple[np.random.Generator, Scene, list[tuple[int, str, int]]]:
    """The slot's random stream, its scene and its utterance plan (always drawn in this order)."""
    rng = np.random.default_rng(np.random.SeedSequence([config.seed, index, STREAM_VERSION]))
    scene = make_scene(rng, f"slot{index:02d}")
    return rng, scene, _plan_utterances(rng, config.scale)


#: Below this many frames (≈ 3 s of rendering) a corpus is rendered in the calling process: starting
#: worker processes would cost more than they save.
PARALLEL_FRAMES = 2000


def generate(config: SyntheticConfig, root: str | Path, quiet: bool = False, jobs: int | None = None) -> dict:
    """Generate the corpus into a store at `root` (atomically); returns what was generated and dropped.

    The slots are independent (each has its own random streams), so `jobs` processes can render them
    side by side (`parallel`), each writing its own slots: the store is the same, byte for byte, for any
    `jobs`. None: one per CPU core this process may use (at most one per slot), or one for a corpus of
    fewer than `PARALLEL_FRAMES` frames.
    """
    start = time.perf_counter()
    total = expected_frames(config)
    if jobs is None:
        jobs = 1 if total < PARALLEL_FRAMES else min(config.n_slots, _usable_cores())
    if jobs < 1:
        raise AddresseeError("jobs", f"is {jobs}; expected 1 or more processes")
    names = [f"slot{i:02d}" for i in range(config.n_slots)]
    meta = {"kind": "synthetic", "config": asdict(config), "generator_version": GENERATOR_VERSION}
    with tqdm(total=total, unit="frame", desc="synthetic corpus", disable=quiet) as bar, atomic_dir(Path(root)) as tmp:
        if jobs == 1:
            reports = [write_slot(config, i, tmp, bar) for i in range(config.n_slots)]
        else:
            from addressee.data.synthetic.parallel import render_in_workers

            reports = render_in_workers(config, tmp, jobs, bar)
        StoreWriter(tmp).finish(names, meta)
    totals = {k: sum(getattr(r, k) for r in reports) for k in asdict(SlotReport())}
    totals["seconds"] = round(time.perf_counter() - start, 2)
    return totals


def _usable_cores() -> int:
    if hasattr(os, "sched_getaffinity"):  # Linux: the cores this process may run on
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def write_slot(config: SyntheticConfig, index: int, store: Path, progress=None) -> SlotReport:
    """Render slot `index` (`render_slot`) and write it into the store being built at `store`."""
    slot, report = render_slot(config, index, progress)
    StoreWriter(store).write_slot(slot)
    return report


def synthetic_store(config: SyntheticConfig, cache: str | Path | None = None, quiet: bool = False) -> Path:
    """The cached store for `config`, generated on first use (and whenever the parameters change)."""
    root = Path(cache) if cache is not None else cache_dir()
    path = root / f"synthetic-{config.key()}"
    if not (path / "store.json").is_file():
        totals = generate(config, path, quiet=quiet)
        atomic_write_bytes(path / "generation.json", json.dumps(totals, indent=2).encode())
        if not quiet:
            print(
                f"generated {path} in {totals['seconds']} s: {totals['utterances']} utterances, "
                f"dropped {totals['dropped_short']} shorter than 5 frames, "
                f"{totals['dropped_missing_face']} with a missing face, "
                f"{totals['dropped_missing_pose']} with a missing pose"
            )
    return path
