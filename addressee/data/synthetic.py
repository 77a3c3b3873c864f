"""The embedded synthetic corpus (SPEC §11): Vernissage's structure, rendered, offline, from a seed.

Ten slots, each with two speakers standing left and right of a robot in a room with paintings. Each
utterance has an addressee; the speaker's head, eyes and body follow a gaze script in which the
addressee is the most likely but not the only target (paintings, the other listener), with
per-speaker idiosyncrasies (how far the head turns, how often they gesture), robot head motion that
shifts and shakes the view, keypoint jitter and misses, blur and lighting changes.

Every frame is *rendered* (a 640×480 image plus the keypoints of both people), then goes through the
same code as a recorded corpus: `order_people`, `crop_face`, `normalise_keypoints` and
`sequence_frames` (SPEC §3.4–3.7), and the offline flip (§5). Nothing downstream sees the script.
It is a test bed: its scores say nothing about real people.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
from tqdm import tqdm

from addressee.data.augment import add_flipped
from addressee.data.frames import crop_face, normalise_keypoints, order_people
from addressee.data.sequences import append_sequences, sequence_frames
from addressee.data.store import FRAME_COLUMNS, SlotData, atomic_write_bytes, write_store
from addressee.paths import cache_dir

GENERATOR_VERSION = 7  # bump when the generator's output changes: invalidates every cache
WIDTH, HEIGHT = 640, 480
FRAME_MS = 80
#: Sequences per slot before flipping at scale 1, ≈ the paper's 529 ROBOT / 645 LEFT+RIGHT over 10
#: slots (SPEC §4), plus GROUP; inflated slightly for utterances later lost to missing faces (§3.6).
QUOTA = {"ROBOT": 55.0, "OTHER": 67.0, "GROUP": 16.0}


@dataclass(frozen=True)
class SyntheticConfig:
    seed: int = 0
    scale: float = 1.0  # 1.0 ≈ the paper's corpus (≈1,800 sequences after flipping)
    n_slots: int = 10
    swap_keypoints: bool = True  # SPEC §5 project default; False = the reference's flip

    def key(self) -> str:
        payload = json.dumps({**asdict(self), "version": GENERATOR_VERSION}, sort_keys=True)
        return hashlib.sha1(payload.encode()).hexdigest()[:12]


# ------------------------------------------------------------------------------------------ the people


@dataclass
class Speaker:
    name: str
    side: int  # 0 = person 1 (image left), 1 = person 2 (image right)
    base_x: float
    base_y: float  # neck height in pixels
    scale: float
    head_gain: float  # fraction of a gaze shift the head follows (some barely move their head)
    focus: float  # probability that a fixation lands on the addressee
    gesture_rate: float
    body_gain: float
    skin: tuple[int, int, int]
    hair: tuple[int, int, int]
    shirt: tuple[int, int, int]


@dataclass
class Scene:
    background: np.ndarray  # [HEIGHT + 2M, WIDTH + 2M, 3], the camera looks at a window of it
    paintings: list[tuple[float, float]]  # (yaw, pitch) in radians, seen from the speakers
    light: float
    speakers: list[Speaker] = field(default_factory=list)


MARGIN = 40  # camera motion room around the visible window


def _make_scene(rng: np.random.Generator, slot: str) -> Scene:
    bg = np.empty((HEIGHT + 2 * MARGIN, WIDTH + 2 * MARGIN, 3), np.uint8)
    wall = rng.integers(140, 215, 3)
    bg[:] = wall
    floor_y = int(HEIGHT * 0.72) + MARGIN
    bg[floor_y:] = (wall * rng.uniform(0.45, 0.65)).astype(np.uint8)
    paintings = []
    for _ in range(int(rng.integers(3, 6))):
        w, h = int(rng.integers(50, 110)), int(rng.integers(40, 80))
        x = int(rng.uniform(0.05, 0.95) * (WIDTH + 2 * MARGIN - w))
        y = int(rng.uniform(0.08, 0.30) * HEIGHT) + MARGIN
        cv2.rectangle(bg, (x - 4, y - 4), (x + w + 4, y + h + 4), (60, 40, 20), -1)
        bg[y : y + h, x : x + w] = rng.integers(30, 230, 3)
        for _ in range(3):
            c = tuple(int(v) for v in rng.integers(0, 255, 3))
            cv2.circle(bg, (x + int(rng.integers(0, w)), y + int(rng.integers(0, h))), int(rng.integers(5, 20)), c, -1)
        # Paintings hang on the side walls and behind the robot: some sit where the other person stands.
        paintings.append((float(rng.choice([-1, 1]) * rng.uniform(0.35, 1.3)), float(rng.uniform(0.1, 0.35))))
    speakers = []
    for side in (0, 1):
        speakers.append(
            Speaker(
                name=f"{slot}-person{side + 1}",
                side=side,
                base_x=(0.30 if side == 0 else 0.70) * WIDTH + rng.normal(0, 18),
                base_y=HEIGHT * 0.43 + rng.normal(0, 12),
                scale=float(rng.uniform(1.2, 1.45)),  # heads of 55–75 px, as at 1.5–2 m from Nao's camera
                head_gain=float(rng.uniform(0.4, 1.0)),
                focus=float(rng.uniform(0.5, 0.85)),
                gesture_rate=float(rng.uniform(0.05, 0.35)),
                body_gain=float(rng.uniform(0.15, 0.45)),
                skin=tuple(int(v) for v in rng.integers([90, 110, 150], [170, 190, 235])),
                hair=tuple(int(v) for v in rng.integers(10, 90, 3)),
                shirt=tuple(int(v) for v in rng.integers(20, 230, 3)),
            )
        )
    return Scene(bg, paintings, float(rng.uniform(0.75, 1.2)), speakers)


# --------------------------------------------------------------------------------- gaze script per frame


def _directions(speaker: Speaker) -> dict[str, tuple[float, float]]:
    """(yaw, pitch) of the robot and the other person as seen by `speaker`; yaw > 0 = toward image right."""
    toward_other = 1.0 if speaker.side == 0 else -1.0
    return {
        "ROBOT": (0.1 * toward_other, -0.6),  # in front of them, at the camera, and small: people look down
        "OTHER": (1.2 * toward_other, 0.0),
    }


@dataclass
class HeadState:
    yaw: float = 0.0
    pitch: float = 0.0
    body: float = 0.0


def _script_utterance(
    rng: np.random.Generator, scene: Scene, speaker: Speaker, addressee: str, n: int, state: HeadState
) -> list[dict]:
    """Per-frame head yaw/pitch, eye direction, body yaw and arm pose for one utterance of n frames."""
    dirs = _directions(speaker)
    target_name = "OTHER" if addressee in ("LEFT", "RIGHT") else "ROBOT"
    frames = []
    fixation_left = 0
    target = dirs[target_name]
    group_turn = 0
    gesture = rng.random() < speaker.gesture_rate
    gesture_dir = dirs[target_name][0] if rng.random() < 0.6 else scene.paintings[rng.integers(len(scene.paintings))][0]
    gesture_start = int(rng.integers(0, max(1, n - 3)))
    for i in range(n):
        if fixation_left <= 0:
            fixation_left = int(rng.integers(3, 14))
            r = rng.random()
            if addressee == "GROUP":  # the robot and the other person, in turn
                group_turn += 1
                target = dirs["ROBOT" if group_turn % 2 else "OTHER"] if r < speaker.focus else None
            else:
                # Vernissage's robot asks about paintings: people answering it often look at them.
                p_addr = speaker.focus * (0.8 if target_name == "ROBOT" else 1.0)
                target = dirs[target_name] if r < p_addr else None
            if target is None:
                if rng.random() < 0.75:
                    target = scene.paintings[rng.integers(len(scene.paintings))]
                else:
                    target = dirs["ROBOT" if target_name == "OTHER" else "OTHER"]
        fixation_left -= 1
        yaw_goal = speaker.head_gain * target[0]
        pitch_goal = 0.7 * target[1]
        state.yaw += 0.5 * (yaw_goal - state.yaw) + rng.normal(0, 0.04)
        state.pitch += 0.5 * (pitch_goal - state.pitch) + rng.normal(0, 0.03)
        state.body += 0.12 * (speaker.body_gain * dirs[target_name][0] - state.body) + rng.normal(0, 0.01)
        state.yaw = float(np.clip(state.yaw, -1.2, 1.2))
        eyes = np.clip(np.array([target[0] - state.yaw, target[1] - state.pitch]), -0.6, 0.6) / 0.6
        arm = 0.0
        if gesture and gesture_start <= i < gesture_start + 6:
            arm = float(np.sin(np.pi * (i - gesture_start + 1) / 7))
        frames.append(
            {
                "yaw": state.yaw,
                "pitch": state.pitch,
                "body": state.body,
                "eyes": eyes,
                "arm": arm,
                "arm_dir": gesture_dir,
            }
        )
    return frames


def _listener_frame(rng: np.random.Generator, listener: Speaker, state: HeadState) -> dict:
    dirs = _directions(listener)
    goal = dirs["OTHER"] if rng.random() < 0.8 else dirs["ROBOT"]
    state.yaw += 0.3 * (listener.head_gain * goal[0] - state.yaw) + rng.normal(0, 0.03)
    state.pitch += 0.3 * (0.6 * goal[1] - state.pitch)
    state.body += 0.05 * (listener.body_gain * goal[0] - state.body)
    return {"yaw": state.yaw, "pitch": state.pitch, "body": state.body, "eyes": np.zeros(2), "arm": 0.0, "arm_dir": 0.0}


# ----------------------------------------------------------------------------------------- rendering

# Head-local 3-D points (x toward image right when facing the camera, y down, z toward the camera).
_HEAD_POINTS = {0: (0, 5, 22), 14: (-9, -5, 17), 15: (9, -5, 17), 16: (-21, 0, -1), 17: (21, 0, -1)}


def _rotate(p: np.ndarray, yaw: float, pitch: float) -> np.ndarray:
    x, y, z = p
    x, z = x * np.cos(yaw) + z * np.sin(yaw), -x * np.sin(yaw) + z * np.cos(yaw)
    y, z = y * np.cos(pitch) - z * np.sin(pitch), y * np.sin(pitch) + z * np.cos(pitch)
    return np.array([x, y, z])


def _person_keypoints(person: Speaker, f: dict, camera: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Pixel COCO-18 keypoints (x, y, conf) of one person in one frame, with jitter and misses."""
    s = person.scale
    kp = np.zeros((18, 3), np.float32)
    neck = np.array([person.base_x + 30 * s * np.sin(f["body"]), person.base_y]) + camera
    cb = np.cos(f["body"])
    half = 52 * s * cb
    head = neck + np.array([8 * s * np.sin(f["yaw"]), -50 * s])
    kp[1, :2] = neck
    kp[2, :2] = neck + [-half, 4 * s]  # RShoulder: image left when facing the camera
    kp[5, :2] = neck + [half, 4 * s]
    for shoulder, elbow, wrist, sign in ((2, 3, 4, -1), (5, 6, 7, 1)):
        raise_ = f["arm"] if np.sign(f["arm_dir"]) == sign else 0.0
        down = np.array([sign * 10 * s, 62 * s])
        out = np.array([np.sin(f["arm_dir"]) * 60 * s, -25 * s])
        kp[elbow, :2] = kp[shoulder, :2] + (1 - raise_) * down + raise_ * out
        kp[wrist, :2] = kp[elbow, :2] + (1 - raise_) * np.array([sign * 4 * s, 55 * s]) + raise_ * out * 0.9
    for hip, knee, ankle, sign in ((8, 9, 10, -1), (11, 12, 13, 1)):
        kp[hip, :2] = neck + [sign * 30 * s * cb, 175 * s]
        kp[knee, :2] = kp[hip, :2] + [0, 120 * s]
        kp[ankle, :2] = kp[knee, :2] + [0, 115 * s]
    visible = np.ones(18, bool)
    for index, point in _HEAD_POINTS.items():
        p = _rotate(np.array(point, float), f["yaw"], f["pitch"])
        kp[index, :2] = head + s * p[:2]
        if index in (16, 17):  # an ear is seen only while the head turns it toward the camera
            visible[index] = (np.sin(f["yaw"]) * (1 if index == 16 else -1)) > -0.35
        else:
            visible[index] = p[2] > 4
    kp[:, :2] += rng.normal(0, 3.0, (18, 2))  # detector jitter
    kp[:, 2] = rng.uniform(0.45, 0.95, 18)
    miss = rng.random(18) < np.where(np.isin(np.arange(18), [4, 7]), 0.08, 0.03)
    miss[0] = rng.random() < 0.002  # a missed nose loses the face: the utterance is dropped (SPEC §3.6)
    inside = (kp[:, 0] >= 0) & (kp[:, 0] <= WIDTH - 1) & (kp[:, 1] >= 0) & (kp[:, 1] <= HEIGHT - 1)
    keep = visible & ~miss & inside
    kp[~keep] = 0.0
    return kp, head


def _draw_person(img: np.ndarray, person: Speaker, f: dict, kp: np.ndarray, head: np.ndarray, talking: float) -> None:
    s = person.scale
    pt = lambda p: (int(round(p[0])), int(round(p[1])))  # noqa: E731
    neck = kp[1, :2] if kp[1, 2] > 0 else head + [0, 50 * s]
    cb = np.cos(f["body"])
    torso = np.array(
        [
            neck + [-52 * s * cb, 4 * s],
            neck + [52 * s * cb, 4 * s],
            neck + [34 * s * cb, 180 * s],
            neck + [-34 * s * cb, 180 * s],
        ]
    )
    trousers = tuple(int(v * 0.4) for v in person.shirt)
    for hip in (8, 11):
        cv2.line(
            img, pt(kp[hip] if kp[hip, 2] > 0 else neck + [0, 175 * s]), pt(neck + [0, 420 * s]), trousers, int(22 * s)
        )
    cv2.fillConvexPoly(img, torso.round().astype(np.int32), person.shirt, lineType=cv2.LINE_AA)
    for a, b in ((2, 3), (3, 4), (5, 6), (6, 7)):
        if kp[a, 2] > 0 and kp[b, 2] > 0:
            cv2.line(img, pt(kp[a]), pt(kp[b]), person.shirt, int(14 * s), cv2.LINE_AA)
    cv2.line(img, pt(neck), pt(head + [0, 20 * s]), person.skin, int(16 * s), cv2.LINE_AA)
    yaw, pitch = f["yaw"], f["pitch"]
    axes = (int(21 * s * (0.85 + 0.15 * abs(np.cos(yaw)))), int(26 * s))
    cv2.ellipse(img, pt(head), axes, 0, 0, 360, person.skin, -1, cv2.LINE_AA)
    hair_c = head + [-10 * s * np.sin(yaw), -12 * s - 6 * s * np.sin(pitch)]
    cv2.ellipse(img, pt(hair_c), (int(22 * s), int(16 * s)), 0, 180, 360, person.hair, -1, cv2.LINE_AA)
    for ear in (16, 17):
        p = _rotate(np.array(_HEAD_POINTS[ear], float), yaw, pitch)
        if p[2] > -12 and abs(np.sin(yaw)) > 0.15:
            cv2.ellipse(img, pt(head + s * p[:2]), (int(4 * s), int(7 * s)), 0, 0, 360, person.skin, -1, cv2.LINE_AA)
    dark = tuple(int(v * 0.35) for v in person.skin)
    for eye in (14, 15):
        p = _rotate(np.array(_HEAD_POINTS[eye], float), yaw, pitch)
        if p[2] > 2:
            centre = head + s * p[:2]
            cv2.ellipse(img, pt(centre), (int(5 * s * max(0.3, p[2] / 17)), int(3 * s)), 0, 0, 360, (235, 235, 235), -1)
            pupil = centre + 3.2 * s * np.asarray(f["eyes"]) * [1, -1]
            cv2.circle(img, pt(pupil), max(1, int(2 * s)), (25, 20, 15), -1, cv2.LINE_AA)
    nose = head + s * _rotate(np.array(_HEAD_POINTS[0], float), yaw, pitch)[:2]
    bridge = head + s * _rotate(np.array([0, -3, 19.0]), yaw, pitch)[:2]
    cv2.line(img, pt(bridge), pt(nose), dark, max(1, int(2 * s)), cv2.LINE_AA)
    mouth = head + s * _rotate(np.array([0, 13, 18.0]), yaw, pitch)[:2]
    cv2.ellipse(
        img, pt(mouth), (int(7 * s * abs(np.cos(yaw)) + 2), int(1 + 4 * s * talking)), 0, 0, 360, (60, 30, 40), -1
    )


def _render(scene: Scene, frames: list[dict], camera: np.ndarray, blur: int, light: float, rng, talk: list[float]):
    """One 640×480 frame and the pixel keypoints of everyone detected in it."""
    ox, oy = int(round(MARGIN - camera[0])), int(round(MARGIN - camera[1]))
    img = scene.background[oy : oy + HEIGHT, ox : ox + WIDTH].copy()
    detections = []
    for person, f, t in zip(scene.speakers, frames, talk, strict=True):
        kp, head = _person_keypoints(person, f, camera, rng)
        _draw_person(img, person, f, kp, head, t)
        detections.append(kp)
    if blur:
        img = cv2.GaussianBlur(img, (blur, blur), 0)
    img = cv2.convertScaleAbs(img, alpha=light, beta=0)
    if rng.random() < 0.05:  # a spurious low-confidence detection (a painting read as a person)
        ghost = np.zeros((18, 3), np.float32)
        ghost[[0, 1, 2, 5], :2] = rng.uniform([0, 0], [WIDTH - 1, HEIGHT * 0.4], (4, 2))
        ghost[[0, 1, 2, 5], 2] = rng.uniform(0.05, 0.2, 4)
        detections.append(ghost)
    rng.shuffle(detections)
    return img, detections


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
    dropped_short: int = 0  # < 5 frames: no sequence (SPEC §3.7)
    dropped_missing_face: int = 0  # SPEC §3.6
    dropped_missing_pose: int = 0
    frames_rendered: int = 0


def render_slot(
    config: SyntheticConfig, index: int, progress: tqdm | None = None, on_frame: Callable[..., None] | None = None
) -> tuple[SlotData, SlotReport]:
    """Simulate, render and preprocess one slot; returns it with flipped copies added.

    `on_frame(image_bgr, detections, speaker, addressee, utterance_id, frame_index, time_ms)` sees every
    rendered frame before preprocessing (figures, the raw-video corpus of issue 4).
    """
    name = f"slot{index:02d}"
    rng, scene, plan = _slot_setup(config, index)
    report = SlotReport(utterances=len(plan))
    states = [HeadState(), HeadState()]
    camera = np.zeros(2)
    drift = np.zeros(2)
    now_ms = 0
    out: dict[str, list] = {"faces": [], "poses": [], "rows": []}
    sequence_id = 0
    for utterance_id, (side, addressee, n) in enumerate(plan):
        # pauses, the robot's turns; utterances start on the 80 ms grid that the raw-video corpus
        # (issue 4) samples, and each frame stands for the centre of its 80 ms window
        now_ms += FRAME_MS * int(rng.integers(4, 32))
        speaker, listener = scene.speakers[side], scene.speakers[1 - side]
        script = _script_utterance(rng, scene, speaker, addressee, n, states[side])
        blur = int(rng.choice([0, 0, 0, 0, 3, 5]))
        utter_faces, utter_poses = [], []
        ok = True
        for i in range(n):
            drift = 0.9 * drift + rng.normal(0, 1.2, 2)  # the robot moves its head: the view drifts and shakes
            camera = np.clip(camera + drift * 0.3, -MARGIN + 4, MARGIN - 4) + rng.normal(0, 1.0, 2)
            per_person = [None, None]
            per_person[side] = script[i]
            per_person[1 - side] = _listener_frame(rng, listener, states[1 - side])
            talk = [0.0, 0.0]
            talk[side] = float(rng.random())
            light = scene.light * (1 + 0.08 * np.sin(now_ms / 3000.0)) + rng.normal(0, 0.02)
            image, detections = _render(scene, per_person, camera, blur, light, rng, talk)
            report.frames_rendered += 1
            if on_frame is not None:
                on_frame(image, detections, speaker, addressee, utterance_id, i, now_ms + FRAME_MS // 2 + i * FRAME_MS)
            if not ok:
                continue  # the utterance is lost (SPEC §3.6), but its frames are still part of the recording
            people = order_people(detections)
            if len(people) < 2:
                ok, reason = False, "pose"
                continue
            pose_px = people[side]
            face = crop_face(cv2.cvtColor(image, cv2.COLOR_BGR2RGB), pose_px)
            if face is None:
                ok, reason = False, "face"
                continue
            utter_faces.append(face)
            utter_poses.append(normalise_keypoints(pose_px, WIDTH, HEIGHT))
        chunks = sequence_frames(n)
        if not chunks:
            report.dropped_short += 1
        elif not ok:
            if reason == "face":
                report.dropped_missing_face += 1
            else:
                report.dropped_missing_pose += 1
        else:
            times = [now_ms + FRAME_MS // 2 + i * FRAME_MS for i in range(n)]
            row = (name, speaker.name, utterance_id, addressee)
            sequence_id = append_sequences(out, chunks, utter_faces, utter_poses, times, row, sequence_id)
        now_ms += n * FRAME_MS
        if progress is not None:
            progress.update(n)
    frames = pd.DataFrame(out["rows"], columns=list(FRAME_COLUMNS)).astype(FRAME_COLUMNS)
    slot = SlotData(name, np.concatenate(out["faces"]), np.concatenate(out["poses"]), frames)
    return add_flipped(slot, config.swap_keypoints), report


def expected_frames(config: SyntheticConfig) -> int:
    return sum(n for i in range(config.n_slots) for _, _, n in _slot_setup(config, i)[2])


def _slot_setup(config: SyntheticConfig, index: int) -> tuple[np.random.Generator, Scene, list[tuple[int, str, int]]]:
    """The slot's random stream, its scene and its utterance plan (always drawn in this order)."""
    rng = np.random.default_rng(np.random.SeedSequence([config.seed, index, GENERATOR_VERSION]))
    scene = _make_scene(rng, f"slot{index:02d}")
    return rng, scene, _plan_utterances(rng, config.scale)


def generate(config: SyntheticConfig, root: str | Path, quiet: bool = False) -> dict:
    """Generate the corpus into a store at `root` (atomically); returns what was generated and dropped."""
    start = time.perf_counter()
    reports: list[SlotReport] = []
    with tqdm(total=expected_frames(config), unit="frame", desc="synthetic corpus", disable=quiet) as bar:

        def slots():
            for i in range(config.n_slots):
                slot, report = render_slot(config, i, bar)
                reports.append(report)
                yield slot

        meta = {"kind": "synthetic", "config": asdict(config), "generator_version": GENERATOR_VERSION}
        write_store(root, slots(), meta)
    totals = {k: sum(getattr(r, k) for r in reports) for k in asdict(SlotReport())}
    totals["seconds"] = round(time.perf_counter() - start, 2)
    return totals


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
