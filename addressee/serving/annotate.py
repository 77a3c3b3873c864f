"""Drawing the estimator's view onto a frame: skeletons, the speaker's face box, a probability bar per
class and the running answer (the frames of `annotated.mp4`)."""

from __future__ import annotations

import cv2
import numpy as np

from addressee.perception.vision.face import face_box
from addressee.perception.vision.frame import ALONE, SIDES
from addressee.perception.vision.keypoints import order_people
from addressee.serving.utterance import Estimate

#: COCO-18 limbs (keypoint pairs) drawn as the skeleton.
LIMBS = (
    (0, 1), (1, 2), (2, 3), (3, 4), (1, 5), (5, 6), (6, 7), (1, 8), (8, 9), (9, 10),
    (1, 11), (11, 12), (12, 13), (0, 14), (14, 16), (0, 15), (15, 17),
)  # fmt: skip
PERSON_COLOURS = ((255, 160, 0), (0, 160, 255))  # BGR: left person blue-ish, right person orange
BAR_COLOUR, TEXT_COLOUR, SPEAKER_COLOUR = (80, 200, 80), (255, 255, 255), (0, 255, 255)
#: The panel's layout in pixels, for OpenCV's Hershey font at the scales below (0.4–0.5: ≈ 12 px capitals):
#: a row per class under a title row, each class's name in a column wide enough for 13 characters, then
#: its bar (the full bar is probability 1) and the probability written over the bar's right part.
PANEL_WIDTH, TITLE_PX, ROW_PX, ANSWER_PX, MARGIN_PX = 250, 26, 18, 22, 6
NAME_CHARS, BAR_X, BAR_PX, VALUE_X = 13, 112, 120, 200


def draw_people(image: np.ndarray, people: list[np.ndarray] | None) -> None:
    for colour, pose in zip(PERSON_COLOURS, order_people(people or []), strict=False):
        seen = pose[:, 2] > 0
        for a, b in LIMBS:
            if seen[a] and seen[b]:
                pa, pb = pose[a, :2].round().astype(int), pose[b, :2].round().astype(int)
                cv2.line(image, tuple(int(v) for v in pa), tuple(int(v) for v in pb), colour, 2, cv2.LINE_AA)
        for x, y in pose[seen, :2].round().astype(int):
            cv2.circle(image, (int(x), int(y)), 3, colour, -1, cv2.LINE_AA)


def draw_face_box(image: np.ndarray, people: list[np.ndarray] | None, speaker: str | None) -> None:
    ordered = order_people(people or [])
    alone = speaker == ALONE
    if speaker is None or len(ordered) != (1 if alone else 2):
        return
    box = face_box(ordered[0 if alone else SIDES[speaker]], image.shape[1], image.shape[0])
    if box is not None:
        x0, y0, side = box
        cv2.rectangle(image, (x0, y0), (x0 + side, y0 + side), SPEAKER_COLOUR, 2)


def draw_panel(image: np.ndarray, classes: tuple[str, ...], latest: Estimate | None, speaker: str | None) -> None:
    """Top-left: who speaks, a bar per class of the latest window, and the utterance's answer so far."""
    height = TITLE_PX + ROW_PX * len(classes) + ANSWER_PX
    overlay = image.copy()
    cv2.rectangle(overlay, (0, 0), (PANEL_WIDTH, height), (0, 0, 0), -1)
    cv2.addWeighted(overlay, 0.55, image, 0.45, 0, dst=image)
    font = cv2.FONT_HERSHEY_SIMPLEX
    cv2.putText(image, f"speaker: {speaker or '-'}", (MARGIN_PX, ROW_PX), font, 0.5, TEXT_COLOUR, 1, cv2.LINE_AA)
    for i, name in enumerate(classes):
        y = TITLE_PX + ROW_PX * i
        p = latest.probs[name] if latest is not None and not latest.reason else float("nan")
        cv2.putText(image, name[:NAME_CHARS], (MARGIN_PX, y + 12), font, 0.42, TEXT_COLOUR, 1, cv2.LINE_AA)
        if np.isfinite(p):
            cv2.rectangle(image, (BAR_X, y + 2), (BAR_X + int(round(BAR_PX * p)), y + 14), BAR_COLOUR, -1)
            cv2.putText(image, f"{p:.2f}", (VALUE_X, y + 12), font, 0.4, TEXT_COLOUR, 1, cv2.LINE_AA)
    if latest is None:
        answer = "answer: -"
    elif latest.reason:
        answer = f"answer: {latest.utterance_prediction or '-'} ({latest.reason})"
    else:
        answer = f"answer: {latest.utterance_prediction}"
    cv2.putText(image, answer, (MARGIN_PX, height - 8), font, 0.5, SPEAKER_COLOUR, 1, cv2.LINE_AA)


def annotate(
    image: np.ndarray,
    people: list[np.ndarray] | None,
    speaker: str | None,
    classes: tuple[str, ...],
    latest: Estimate | None,
) -> np.ndarray:
    """A copy of `image` with the skeletons, the speaker's face box and the panel drawn on it."""
    out = image.copy()
    draw_people(out, people)
    draw_face_box(out, people, speaker)
    draw_panel(out, classes, latest, speaker)
    return out
