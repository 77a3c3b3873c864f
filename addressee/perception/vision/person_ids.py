"""Stable ids for the people a pose source finds, frame after frame: each COCO-18 pose of a frame is matched
to the nearest person of the frame before (by the centre of their detected keypoints, within half the
size of that person's box), the nearest pairs first; a pose left unmatched is a new person with a new id,
and a person unseen for `keep_frames` frames is forgotten. MediaPipe's landmarker tracks people inside
its graph but reports no ids; the passes find people afresh each frame."""

from __future__ import annotations

import numpy as np


def centre_and_size(pose: np.ndarray) -> tuple[np.ndarray, float] | None:
    """The centre of a pose's detected keypoints [2] and the longer side of their box (None: none)."""
    found = pose[:, 2] > 0
    if not found.any():
        return None
    xy = pose[found, :2]
    return xy.mean(axis=0), float(max((xy.max(axis=0) - xy.min(axis=0)).max(), 1.0))


class PersonIds:
    """`assign(poses)` → an id for each pose [18, 3] of a frame, stable while the person stays in view."""

    def __init__(self, keep_frames: int = 3, reach: float = 0.5):
        self.keep_frames, self.reach = keep_frames, reach
        self.next_id = 0
        self.people: dict[int, tuple[np.ndarray, float, int]] = {}  # id → centre, size, frames unseen

    def assign(self, poses: list[np.ndarray]) -> list[int]:
        measured = [centre_and_size(p) for p in poses]
        pairs = []
        for k, found in enumerate(measured):
            if found is None:
                continue
            for person, (centre, size, _) in self.people.items():
                distance = float(np.linalg.norm(found[0] - centre))
                if distance <= self.reach * size:
                    pairs.append((distance, k, person))
        ids: list[int | None] = [None] * len(poses)
        taken: set[int] = set()
        for _, k, person in sorted(pairs):
            if ids[k] is None and person not in taken:
                ids[k] = person
                taken.add(person)
        for k in range(len(poses)):
            if ids[k] is None:
                ids[k], self.next_id = self.next_id, self.next_id + 1
        unseen = {p: (c, s, n + 1) for p, (c, s, n) in self.people.items() if p not in ids and n + 1 < self.keep_frames}
        seen = {i: (f[0], f[1], 0) for i, f in zip(ids, measured, strict=True) if f is not None and i is not None}
        self.people = {**unseen, **seen}
        return [int(i) for i in ids if i is not None]
