"""Who speaks from sound, in the image: each person's bearing from their pose and the camera's field of
view, and the person who stands nearest the direction a stretch of speech came from (docs/speakers.md).
Azimuths are the robot's (addressee.perception.audio.microphones)."""

from __future__ import annotations

import math

import numpy as np

from addressee.perception.audio.direction import angle_between
from addressee.perception.audio.microphones import bearing_deg
from addressee.perception.vision.keypoints import L_SHOULDER, NECK, NOSE, R_SHOULDER, order_people


def person_bearing(pose_px: np.ndarray, width: int, hfov_deg: float) -> float | None:
    """The azimuth of a person (COCO-18 pose in pixels [18, 3]) in an image `width` pixels wide from a
    camera with horizontal field of view `hfov_deg`: from the x of the nose, else the neck, else the mean
    of the detected shoulders (where the mouth is, or is below); None when none of them is detected."""
    pose = np.asarray(pose_px, dtype=np.float64)
    for points in ((NOSE,), (NECK,), (R_SHOULDER, L_SHOULDER)):
        found = [pose[k, 0] for k in points if pose[k, 2] > 0]
        if found:
            return bearing_deg(float(np.mean(found)), width, hfov_deg)
    return None


def bearings(people: list[np.ndarray], width: int, hfov_deg: float) -> dict[str, float]:
    """Each side's person ("left", "right": `order_people`'s two, left to right) → their azimuth. Empty
    with fewer than two people (who is who needs both, method §3.4); a person without a bearing is left out."""
    ordered = order_people(people)
    if len(ordered) < 2:
        return {}
    found = {side: person_bearing(pose, width, hfov_deg) for side, pose in zip(("left", "right"), ordered, strict=True)}
    return {side: azimuth for side, azimuth in found.items() if azimuth is not None}


def side_of(azimuth_deg: float, bearings: dict[str, float]) -> tuple[str | None, float]:
    """The side whose person's bearing is nearest `azimuth_deg`, and the margin (degrees): how much
    farther the next nearest is (inf with one person). (None, 0.0) with nobody or no azimuth (nan)."""
    if not bearings or not math.isfinite(azimuth_deg):
        return None, 0.0
    gaps = sorted((angle_between(azimuth_deg, azimuth), side) for side, azimuth in bearings.items())
    margin = gaps[1][0] - gaps[0][0] if len(gaps) > 1 else math.inf
    return gaps[0][1], margin
