"""Sanity checks for explanations: do they follow the model and the information, or the input alone?

- `planted_cue_store`: a copy of a store in which only one modality carries the label. The other
  modality's sequences are shuffled within each slot, so that it keeps its look but loses its link
  to the labels. For "pose", the synthetic corpus's poses are too weak a cue to learn in a brief
  training (a pose-only model reaches a weighted F1 of about 0.3 on the tests' tiny corpus), so a
  cue is planted as well: both wrists are set to a height that depends on the addressee (a raised
  hand), detected, with a little noise. For "face", the faces are left as they are: in the
  synthetic corpus they carry the label.
- `rank_correlation`: the Spearman correlation of two attribution maps, row by row (average ranks for
  ties), over the elements `keep` marks. This is the measure of the model-randomisation check of
  Adebayo et al. (2018), "Sanity checks for saliency maps": the attributions of a trained model
  against those of the same architecture re-initialised.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import numpy as np
import pandas as pd

from addressee.data.store import FACE_SHAPE, FRAMES_PER_SEQUENCE, POSE_SHAPE, SequenceStore, SlotData, write_store

#: How the sanity checks train on a planted-cue store (train.py overrides, beside data=store data.path=…):
#: intermediate fusion, briefly, at a small face size: about 25 s on 2 CPU cores for the tests' tiny corpus.
#: The weights tested and explained are those with the lowest val/loss, not the last epoch's. On one VM, at one thread,
#: the last epoch of the face-informative run scored a weighted F1 of 0.56 against 0.75 for the best
#: epoch, and 40 epochs ended at 0.19: this short training does not settle.
PLANTED_TRAINING = (
    "data.val_per_class=3", "logger=none", "input.image_size=48", "trainer.max_epochs=20", "callbacks/checkpoint=best",
)  # fmt: skip
#: Model randomisation re-initialises the network with these seeds; ρ is averaged over them.
RESEEDS = (1, 2, 3)

#: The planted pose cue: each addressee's wrist height (normalised image coordinates, y down).
WRIST_HEIGHT = {"ROBOT": -0.6, "LEFT": 0.0, "RIGHT": 0.6, "GROUP": 0.9}
WRISTS = (4, 7)  # COCO-18 right and left wrist


def planted_cue_store(source: str | Path, out: str | Path, informative: Literal["face", "pose"], seed: int = 0) -> Path:
    """`source`'s slots with only the `informative` modality carrying the label (module docstring)."""
    if informative not in ("face", "pose"):
        raise ValueError(f"informative must be 'face' or 'pose', not {informative!r}")
    rng = np.random.default_rng(seed)
    store = SequenceStore(source)
    slots = []
    t = FRAMES_PER_SEQUENCE
    for slot in store.slots:
        n = slot.n_sequences
        faces = np.array(slot.faces).reshape(n, t, *FACE_SHAPE)
        poses = np.array(slot.poses).reshape(n, t, *POSE_SHAPE)
        shuffled = rng.permutation(n)
        if informative == "pose":
            faces = faces[shuffled]
            addressees = slot.frames["addressee"].to_numpy()[::t]
            height = np.array([WRIST_HEIGHT[a] for a in addressees], dtype=np.float32)[:, None]
            for joint in WRISTS:
                poses[:, :, joint, 1] = np.clip(height + rng.normal(0, 0.05, (n, t)), -1, 1).astype(np.float32)
                poses[:, :, joint, 2] = 1.0
        else:
            poses = poses[shuffled]
        slots.append(SlotData(slot.name, faces.reshape(-1, *FACE_SHAPE), poses.reshape(-1, *POSE_SHAPE), slot.frames))
    meta = {**store.meta, "planted_cue": {"informative": informative, "seed": seed}}
    return write_store(out, slots, meta)


def rank_correlation(a: np.ndarray, b: np.ndarray, keep: np.ndarray | None = None) -> np.ndarray:
    """Spearman's ρ between `a[i]` and `b[i]` for each row i (flattened; `keep[i]` selects elements)."""
    a, b = a.reshape(len(a), -1), b.reshape(len(b), -1)
    keep = np.ones_like(a, dtype=bool) if keep is None else keep.reshape(len(a), -1)
    out = np.full(len(a), np.nan)
    for i in range(len(a)):
        x, y = pd.Series(a[i][keep[i]]).rank(), pd.Series(b[i][keep[i]]).rank()
        if len(x) > 1 and x.std() > 0 and y.std() > 0:
            out[i] = float(np.corrcoef(x, y)[0, 1])
    return out
