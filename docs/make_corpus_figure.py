"""Draw docs/synthetic_corpus.png: rendered frames with keypoints and the resulting face crops per class.

python docs/make_corpus_figure.py            (make figure)
"""

from __future__ import annotations

from pathlib import Path

import cv2
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from addressee.data.synthetic import SyntheticConfig, render_slot  # noqa: E402
from addressee.perception.vision.face import face_box  # noqa: E402
from addressee.perception.vision.keypoints import order_people  # noqa: E402

# COCO-18 limbs, for drawing
LIMBS = [
    (1, 2),
    (2, 3),
    (3, 4),
    (1, 5),
    (5, 6),
    (6, 7),
    (1, 8),
    (8, 9),
    (9, 10),
    (1, 11),
    (11, 12),
    (12, 13),
    (1, 0),
    (0, 14),
    (14, 16),
    (0, 15),
    (15, 17),
]
OUT = Path(__file__).resolve().parent / "synthetic_corpus.png"


def main() -> None:
    shots: dict[int, tuple] = {}

    def keep(image, detections, speaker, addressee, utterance, frame, time_ms):
        if frame == 4:
            shots[utterance] = (image.copy(), [d.copy() for d in detections], speaker.side, addressee)

    slot, _ = render_slot(SyntheticConfig(), 0, on_frame=keep)
    table = slot.frames.iloc[::10].reset_index(drop=True)
    faces = np.asarray(slot.faces).reshape(-1, 10, 50, 50, 3)
    fig, axes = plt.subplots(4, 2, figsize=(13, 11), gridspec_kw={"width_ratios": [1, 1.6]})
    for row, addressee in enumerate(["ROBOT", "LEFT", "RIGHT", "GROUP"]):
        candidates = table[(table["addressee"] == addressee) & ~table["flipped"] & (table["position"] == 0)]
        sequence = candidates.index[0]
        image, detections, side, _ = shots[int(candidates["utterance"].iloc[0])]
        people = order_people(detections)
        for person, colour in zip(people, [(0, 0, 255), (255, 128, 0)], strict=False):
            for a, b in LIMBS:
                if person[a, 2] > 0 and person[b, 2] > 0:
                    cv2.line(image, tuple(person[a, :2].astype(int)), tuple(person[b, :2].astype(int)), colour, 2)
            for x, y, c in person:
                if c > 0:
                    cv2.circle(image, (int(x), int(y)), 3, (0, 255, 255), -1)
        x0, y0, size = face_box(people[side], image.shape[1], image.shape[0])
        cv2.rectangle(image, (x0, y0), (x0 + size, y0 + size), (0, 255, 0), 2)
        axes[row, 0].imshow(cv2.cvtColor(image, cv2.COLOR_BGR2RGB))
        who = "left" if side == 0 else "right"
        axes[row, 0].set_title(f"{addressee}: the {who} person speaks (frame 5 of the utterance)", fontsize=10)
        axes[row, 1].imshow(np.concatenate(list(faces[sequence]), axis=1))
        axes[row, 1].set_title(f"the 10 face crops of its first sequence (50×50, {addressee})", fontsize=10)
        for ax in axes[row]:
            ax.axis("off")
    fig.suptitle(
        "Synthetic corpus (seed 0, slot00): rendered frames with COCO-18 keypoints, face box, crops", fontsize=12
    )
    fig.tight_layout()
    fig.savefig(OUT, dpi=80)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
