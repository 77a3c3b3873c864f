"""Rendering one 640×480 frame of a synthetic slot: both people drawn from their gaze-script pose, and the
COCO-18 keypoints a detector would report for them (jitter, misses, the odd ghost detection)."""

from __future__ import annotations

import cv2
import numpy as np

from addressee.data.synthetic.scene import HEIGHT, MARGIN, WIDTH, Scene, Speaker

# Face-local 3-D points (x toward image right when facing the camera, y down, z toward the camera).
_FACE_POINTS = {0: (0, 5, 22), 14: (-9, -5, 17), 15: (9, -5, 17), 16: (-21, 0, -1), 17: (21, 0, -1)}


def _rotate(p: np.ndarray, yaw: float, pitch: float) -> np.ndarray:
    x, y, z = p
    x, z = x * np.cos(yaw) + z * np.sin(yaw), -x * np.sin(yaw) + z * np.cos(yaw)
    y, z = y * np.cos(pitch) - z * np.sin(pitch), y * np.sin(pitch) + z * np.cos(pitch)
    return np.array([x, y, z])


def _person_keypoints(
    person: Speaker, f: dict, camera: np.ndarray, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Pixel COCO-18 keypoints (x, y, conf) of one person in one frame, with jitter and misses, and the
    face's centre in pixels."""
    s = person.scale
    kp = np.zeros((18, 3), np.float32)
    neck = np.array([person.base_x + 30 * s * np.sin(f["body"]), person.base_y]) + camera
    cb = np.cos(f["body"])
    half = 52 * s * cb
    face_centre = neck + np.array([8 * s * np.sin(f["yaw"]), -50 * s])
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
    for index, point in _FACE_POINTS.items():
        p = _rotate(np.array(point, float), f["yaw"], f["pitch"])
        kp[index, :2] = face_centre + s * p[:2]
        if index in (16, 17):  # an ear is seen only while the face turns it toward the camera
            visible[index] = (np.sin(f["yaw"]) * (1 if index == 16 else -1)) > -0.35
        else:
            visible[index] = p[2] > 4
    kp[:, :2] += rng.normal(0, 3.0, (18, 2))  # detector jitter
    kp[:, 2] = rng.uniform(0.45, 0.95, 18)
    miss = rng.random(18) < np.where(np.isin(np.arange(18), [4, 7]), 0.08, 0.03)
    miss[0] = rng.random() < 0.002  # a missed nose loses the face: the utterance is dropped (method §3.6)
    inside = (kp[:, 0] >= 0) & (kp[:, 0] <= WIDTH - 1) & (kp[:, 1] >= 0) & (kp[:, 1] <= HEIGHT - 1)
    keep = visible & ~miss & inside
    kp[~keep] = 0.0
    return kp, face_centre


def _draw_person(
    img: np.ndarray, person: Speaker, f: dict, kp: np.ndarray, face_centre: np.ndarray, talking: float
) -> None:
    s = person.scale
    pt = lambda p: (int(round(p[0])), int(round(p[1])))  # noqa: E731
    neck = kp[1, :2] if kp[1, 2] > 0 else face_centre + [0, 50 * s]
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
    cv2.line(img, pt(neck), pt(face_centre + [0, 20 * s]), person.skin, int(16 * s), cv2.LINE_AA)
    yaw, pitch = f["yaw"], f["pitch"]
    axes = (int(21 * s * (0.85 + 0.15 * abs(np.cos(yaw)))), int(26 * s))
    cv2.ellipse(img, pt(face_centre), axes, 0, 0, 360, person.skin, -1, cv2.LINE_AA)
    hair_c = face_centre + [-10 * s * np.sin(yaw), -12 * s - 6 * s * np.sin(pitch)]
    cv2.ellipse(img, pt(hair_c), (int(22 * s), int(16 * s)), 0, 180, 360, person.hair, -1, cv2.LINE_AA)
    for ear in (16, 17):
        p = _rotate(np.array(_FACE_POINTS[ear], float), yaw, pitch)
        if p[2] > -12 and abs(np.sin(yaw)) > 0.15:
            cv2.ellipse(
                img, pt(face_centre + s * p[:2]), (int(4 * s), int(7 * s)), 0, 0, 360, person.skin, -1, cv2.LINE_AA
            )
    dark = tuple(int(v * 0.35) for v in person.skin)
    for eye in (14, 15):
        p = _rotate(np.array(_FACE_POINTS[eye], float), yaw, pitch)
        if p[2] > 2:
            centre = face_centre + s * p[:2]
            cv2.ellipse(img, pt(centre), (int(5 * s * max(0.3, p[2] / 17)), int(3 * s)), 0, 0, 360, (235, 235, 235), -1)
            pupil = centre + 3.2 * s * np.asarray(f["eyes"]) * [1, -1]
            cv2.circle(img, pt(pupil), max(1, int(2 * s)), (25, 20, 15), -1, cv2.LINE_AA)
    nose = face_centre + s * _rotate(np.array(_FACE_POINTS[0], float), yaw, pitch)[:2]
    bridge = face_centre + s * _rotate(np.array([0, -3, 19.0]), yaw, pitch)[:2]
    cv2.line(img, pt(bridge), pt(nose), dark, max(1, int(2 * s)), cv2.LINE_AA)
    mouth = face_centre + s * _rotate(np.array([0, 13, 18.0]), yaw, pitch)[:2]
    cv2.ellipse(
        img, pt(mouth), (int(7 * s * abs(np.cos(yaw)) + 2), int(1 + 4 * s * talking)), 0, 0, 360, (60, 30, 40), -1
    )


def render_frame(scene: Scene, frames: list[dict], camera: np.ndarray, blur: int, light: float, rng, talk: list[float]):
    """One 640×480 frame and the pixel keypoints of everyone detected in it."""
    ox, oy = int(round(MARGIN - camera[0])), int(round(MARGIN - camera[1]))
    img = scene.background[oy : oy + HEIGHT, ox : ox + WIDTH].copy()
    detections = []
    for person, f, t in zip(scene.speakers, frames, talk, strict=True):
        kp, face_centre = _person_keypoints(person, f, camera, rng)
        _draw_person(img, person, f, kp, face_centre, t)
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
