"""OpenPose JSON (`*_keypoints.json`, `people[].pose_keypoints_2d`) → COCO-18 poses in pixels: one of the
two pose sources (the other is `mediapipe`); both return what `speaker_frame` takes."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from addressee.errors import AddresseeError
from addressee.perception.vision.keypoints import pixel_keypoints

#: BODY_25 index of each COCO-18 keypoint (BODY_25 adds MidHip at 8 and six foot points at 19–24).
BODY25_TO_COCO18 = np.array([0, 1, 2, 3, 4, 5, 6, 7, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18])
_FRAME_NUMBER = re.compile(r"(\d+)_keypoints\.json$")


def to_coco18(values: list[float], where: str | Path) -> np.ndarray:
    """A flat `pose_keypoints_2d` list (COCO-18: 54 values, BODY_25: 75) → float32 [18, 3]."""
    pose = np.asarray(values, dtype=np.float32)
    if pose.size == 18 * 3:
        return pose.reshape(18, 3)
    if pose.size == 25 * 3:
        return pose.reshape(25, 3)[BODY25_TO_COCO18]
    raise AddresseeError(
        where, f"a person has {pose.size // 3} keypoints ({pose.size} values); expected 18 (COCO) or 25 (BODY_25)"
    )


def read_openpose_json(path: str | Path, width: int, height: int, normalised: bool = False) -> list[np.ndarray]:
    """Every detected person of one frame as a pixel-space pose [18, 3] (undetected keypoints (0, 0, 0)).

    `normalised`: the file was written with `--keypoint_scale 4` (x, y in [-1, 1])."""
    path = Path(path)
    try:
        document = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError, UnicodeDecodeError) as err:
        raise AddresseeError(path, f"is not readable JSON ({err})") from None
    people = document.get("people") if isinstance(document, dict) else None
    if not isinstance(people, list):
        raise AddresseeError(path, "has no 'people' list")
    poses = []
    for person in people:
        values = person.get("pose_keypoints_2d") if isinstance(person, dict) else None
        if not isinstance(values, list):
            raise AddresseeError(path, "a person has no 'pose_keypoints_2d' list")
        pose = to_coco18(values, path)
        if not np.isfinite(pose).all():
            raise AddresseeError(path, "a person's keypoints hold NaN or infinite values")
        if normalised:
            pose = pixel_keypoints(pose, width, height)
        pose[pose[:, 2] <= 0] = 0.0
        poses.append(pose)
    return poses


def index_openpose(folder: str | Path) -> dict[int, Path]:
    """OpenPose's `<video>_<frame number>_keypoints.json` files in `folder`, by frame number."""
    folder = Path(folder)
    if not folder.is_dir():
        raise AddresseeError(folder, "OpenPose folder is missing")
    index = {}
    for path in folder.iterdir():
        match = _FRAME_NUMBER.search(path.name)
        if match:
            index[int(match.group(1))] = path
    if not index:
        raise AddresseeError(folder, "holds no *_keypoints.json files")
    return index
