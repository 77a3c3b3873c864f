"""Which face crops MediaPipe yields with `pose.mediapipe.face_rule` off (`none`) and on (`eyes`): contact
sheets to count by eye, and counts.

    python benchmarks/check_mediapipe_faces.py [VIDEO ...] [IMAGE ...] [--every 4] --out DIR

Every person `MediaPipePose` finds in a frame (a video's every N-th frame, or an image) is a person-frame;
its face crop is the method §3.5 crop (`crop_face`, centred on the nose) that preprocessing and serving
store. Both settings run over the same frames (the rule changes no body keypoint, so they find the same
people); written to DIR:

- `faces_none.png`: every crop without the rule, one tile per person-frame, labelled with its number,
  frame and person, and whether the rule keeps it (green, `kept`) or rejects it (red, `rejected`);
- `faces_eyes.png`: the crops the rule keeps, with the same numbers;
- `faces.csv`: one row per person-frame (source, frame, person, whether each setting gives a crop, the
  eyes' horizontal order in pixels).

The counts are printed as a table. Whether a crop shows a face is for a person to judge on the sheets
(docs/preprocessing.md, "Faces MediaPipe cannot see"). Needs MediaPipe (`make mediapipe`).
"""

from __future__ import annotations

import argparse
import csv
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from addressee.perception.vision.face import FACE_SIZE, crop_face
from addressee.perception.vision.mediapipe import COCO18_FACE, MediaPipePose

IMAGE_SUFFIXES = {".jpg", ".jpeg", ".png", ".bmp"}
SETTINGS = ("none", "eyes")
TILE = 2 * FACE_SIZE  # each 50×50 crop shown at twice its size (nearest neighbour: its real pixels)
LABEL = 28  # pixels of text under a tile
COLUMNS = 12


@dataclass
class PersonFrame:
    source: str
    frame: str
    person: int
    crops: dict[str, np.ndarray | None]  # setting → BGR crop [50, 50, 3] or None
    eyes_dx: float  # REye → LEye horizontal offset in pixels without the rule (> 0: facing the camera)


def frames(paths: list[Path], every: int):
    """(source, frame label, BGR image) for every N-th frame of each video and every image."""
    for path in paths:
        if path.suffix.lower() in IMAGE_SUFFIXES:
            image = cv2.imread(str(path))
            if image is None:
                raise SystemExit(f"{path}: not a readable image")
            yield "images", path.stem[-6:], image
            continue
        video = cv2.VideoCapture(str(path))
        if not video.isOpened():
            raise SystemExit(f"{path}: not a readable video")
        k = 0
        while True:
            ok, image = video.read()
            if not ok:
                break
            if k % every == 0:
                yield path.name, f"f{k:04d}", image
            k += 1
        video.release()


def measure(paths: list[Path], every: int) -> tuple[list[PersonFrame], dict[str, int]]:
    """Every person-frame, and how many frames each source gave (a video's name, or "images")."""
    estimators = {setting: MediaPipePose(face_rule=setting) for setting in SETTINGS}
    found, read = [], {}
    try:
        for source, label, image in frames(paths, every):
            read[source] = read.get(source, 0) + 1
            people = {setting: estimator(image) for setting, estimator in estimators.items()}
            if len(people["none"]) != len(people["eyes"]):
                raise SystemExit(f"{source} {label}: the two settings found different people")
            for k, (plain, ruled) in enumerate(zip(people["none"], people["eyes"], strict=True)):
                body = np.delete(np.arange(18), COCO18_FACE)
                if not np.allclose(plain[body], ruled[body]):
                    raise SystemExit(f"{source} {label}: the rule changed a body keypoint")
                eyes = plain[15, 0] - plain[14, 0] if plain[14, 2] > 0 and plain[15, 2] > 0 else float("nan")
                crops = {"none": crop_face(image, plain), "eyes": crop_face(image, ruled)}
                found.append(PersonFrame(source, label, k, crops, float(eyes)))
    finally:
        for estimator in estimators.values():
            estimator.close()
    return found, read


def tile(crop: np.ndarray, text: str, kept: bool) -> np.ndarray:
    out = np.full((TILE + LABEL, TILE, 3), 255, dtype=np.uint8)
    out[:TILE] = cv2.resize(crop, (TILE, TILE), interpolation=cv2.INTER_NEAREST)
    colour = (0, 140, 0) if kept else (0, 0, 200)
    cv2.rectangle(out, (0, 0), (TILE - 1, TILE - 1), colour, 2)
    for line, words in enumerate(text.split("\n")):
        cv2.putText(out, words, (2, TILE + 11 + 12 * line), cv2.FONT_HERSHEY_SIMPLEX, 0.36, colour, 1, cv2.LINE_AA)
    return out


def contact_sheet(tiles: list[np.ndarray]) -> np.ndarray:
    blank = np.full((TILE + LABEL, TILE, 3), 255, dtype=np.uint8)
    tiles = tiles + [blank] * (-len(tiles) % COLUMNS) if tiles else [blank]
    rows = [np.concatenate(tiles[i : i + COLUMNS], axis=1) for i in range(0, len(tiles), COLUMNS)]
    return np.concatenate(rows, axis=0)


def write(found: list[PersonFrame], out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    for setting in SETTINGS:
        tiles = []
        for number, pf in enumerate(found):
            if pf.crops[setting] is not None:
                kept = pf.crops["eyes"] is not None
                text = f"#{number} {pf.frame} p{pf.person}\n{'kept' if kept else 'rejected'}"
                tiles.append(tile(pf.crops[setting], text, kept))
        cv2.imwrite(str(out / f"faces_{setting}.png"), contact_sheet(tiles))
    with open(out / "faces.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["number", "source", "frame", "person", "crop_none", "crop_eyes", "eyes_dx_px"])
        for number, pf in enumerate(found):
            crops = [int(pf.crops[s] is not None) for s in SETTINGS]
            writer.writerow([number, pf.source, pf.frame, pf.person, *crops, f"{pf.eyes_dx:.2f}"])


def print_table(found: list[PersonFrame], read: dict[str, int]) -> None:
    print("| source | frames | person-frames | faces without the rule (none) | faces with the rule (eyes) |")
    print("|---|---|---|---|---|")
    groups = [(source, n, [pf for pf in found if pf.source == source]) for source, n in read.items()]
    if len(groups) > 1:
        groups.append(("all", sum(read.values()), found))
    for name, n, group in groups:
        counts = [sum(pf.crops[s] is not None for pf in group) for s in SETTINGS]
        print(f"| {name} | {n} | {len(group)} | {counts[0]} | {counts[1]} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("inputs", nargs="+", type=Path, help="videos and/or images (.jpg, .jpeg, .png, .bmp)")
    parser.add_argument("--every", type=int, default=4, help="every N-th frame of a video (default 4)")
    parser.add_argument("--out", type=Path, required=True, help="folder for the contact sheets and faces.csv")
    args = parser.parse_args()
    if args.every < 1:
        parser.error("--every must be 1 or more")
    found, read = measure(args.inputs, args.every)
    write(found, args.out)
    print_table(found, read)
    print(f"contact sheets: {args.out / 'faces_none.png'}, {args.out / 'faces_eyes.png'}")


if __name__ == "__main__":
    main()
