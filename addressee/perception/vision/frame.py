"""The one per-frame step (method §3.4–3.6): a camera frame and the people in it → the speaker's face crop
and pose, or why there is none. The synthetic generator, preprocessing and serving all call it, so a
recorded corpus, the generated one and a live stream are cut the same way."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from addressee.perception.vision.face import crop_face
from addressee.perception.vision.keypoints import normalise_keypoints, order_people

#: Why a frame gives no speaker frame (method §3.6 drops an offline utterance for either).
MISSING_POSE = "missing pose"
MISSING_FACE = "missing face"
#: A lone speaker's frame with someone else in it: whose face is the speaker's is no longer known.
NOT_ALONE = "not alone"
#: The speaker who is the one person in view: a robot's commonest case, not the two-person setting of the
#: paper (method §3.4 needs both people to say who is who; docs/deviations.md).
ALONE = "alone"
#: Where each speaker stands in the robot's view (method §2: person 1 on its left), or alone in it.
SIDES = {"left": 0, "right": 1, ALONE: 2}


@dataclass(frozen=True)
class SpeakerFrame:
    """The speaker's face uint8 [50, 50, 3] RGB and pose float32 [18, 3] (x, y in [-1, 1], method §3.3), or
    `reason` (MISSING_POSE, MISSING_FACE) with both None."""

    face: np.ndarray | None
    pose: np.ndarray | None
    reason: str | None = None


def speaker_frame(image: np.ndarray | Callable[[], np.ndarray], people: list[np.ndarray], side: int) -> SpeakerFrame:
    """One frame → the speaker's `SpeakerFrame`.

    `image`: the BGR frame [H, W, 3] as OpenCV reads it, or a function that reads it — called only once
    the speaker's pose is found, so a frame without both people is never decoded. `people`: every
    detected person's COCO-18 pose in pixels [18, 3] (any pose source). `side`: the speaker's place,
    0 = left (person 1), 1 = right (method §3.4: who is who needs both people in the frame), or
    2 (`SIDES[ALONE]`): the one person in view, in a frame that must hold exactly one (none: MISSING_POSE;
    two or more: NOT_ALONE).
    """
    ordered = order_people(people)
    if side == SIDES[ALONE]:
        if len(ordered) != 1:
            return SpeakerFrame(None, None, MISSING_POSE if not ordered else NOT_ALONE)
        pose_px = ordered[0]
    elif len(ordered) < 2:
        return SpeakerFrame(None, None, MISSING_POSE)
    else:
        pose_px = ordered[side]
    if callable(image):
        image = image()
    face = crop_face(image, pose_px)  # crop, then BGR → RGB: the same pixels, 1/100 of the work
    if face is None:
        return SpeakerFrame(None, None, MISSING_FACE)
    height, width = image.shape[:2]
    return SpeakerFrame(cv2.cvtColor(face, cv2.COLOR_BGR2RGB), normalise_keypoints(pose_px, width, height))
