"""The LightningDataModule: one fold of a sequence store, batches of whole sequences.

Batches hold the store's own tensors, uint8 50×50 crops and raw poses: resizing to 160×160,
normalisation and the online augmentation are the model's input transform
(`addressee.models.transform`), run on the device as batched tensor ops, so the CPU never has to keep
up with a GPU image by image, and an exported or streaming model applies the very same transform.
"""

from __future__ import annotations

from pathlib import Path

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset

from addressee.data.folds import FoldSplit, split_fold
from addressee.data.store import SequenceStore
from addressee.errors import AddresseeError
from addressee.labels import Labeling, class_names, encode


class SequenceSet(Dataset):
    """Whole batches by index list (`__getitems__`): one NumPy gather per batch, no per-frame work."""

    def __init__(self, faces: np.ndarray, poses: np.ndarray, labels: np.ndarray, info: dict[str, np.ndarray]):
        self.faces = torch.from_numpy(faces)  # uint8 [N, 10, 50, 50, 3]
        self.poses = torch.from_numpy(poses)  # float32 [N, 10, 18, 3]
        self.labels = torch.from_numpy(labels)
        self.info = {k: torch.from_numpy(np.asarray(v, dtype=np.int64)) for k, v in info.items()}

    def __len__(self) -> int:
        return len(self.labels)

    def __getitems__(self, indices: list[int]) -> dict[str, torch.Tensor]:
        index = torch.as_tensor(indices, dtype=torch.long)
        batch = {"faces": self.faces[index], "poses": self.poses[index], "label": self.labels[index], "index": index}
        batch.update({k: v[index] for k, v in self.info.items()})
        return batch

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        return {k: v[0] for k, v in self.__getitems__([i]).items()}


def _batch_as_is(batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    return batch  # `__getitems__` already built the batch


def synthetic_config(synthetic: dict | None, flip: dict | None):
    """The `SyntheticConfig` of a `data` config's `synthetic` and `flip` settings."""
    from addressee.data.synthetic import SyntheticConfig  # only when the synthetic corpus is the source

    return SyntheticConfig(**(synthetic or {}), swap_keypoints=bool((flip or {}).get("swap_keypoints", True)))


def resolve_store(
    source: str, path: str | None, synthetic: dict | None, flip: dict | None, quiet: bool = False
) -> Path:
    """The store a `data` config names: the cached synthetic corpus, or an existing store directory."""
    if source == "synthetic":
        from addressee.data.synthetic import synthetic_store

        return synthetic_store(synthetic_config(synthetic, flip), cache=path, quiet=quiet)
    if source == "store":
        if not path:
            raise AddresseeError("data.path", "is required with data=store (data.path=DIR)")
        return Path(path).expanduser()
    raise AddresseeError("data.source", f"unknown source {source!r}; expected 'synthetic' or 'store'")


class AddresseeDataModule(L.LightningDataModule):
    def __init__(
        self,
        name: str = "synthetic",
        source: str = "synthetic",
        path: str | None = None,
        synthetic: dict | None = None,
        flip: dict | None = None,
        labeling: Labeling = "three_class",
        fold: int = 0,
        val_per_class: int = 30,
        seed: int = 0,
        batch_size: int = 10,
        num_workers: int = 0,
        quiet: bool = False,
    ):
        super().__init__()
        self.name = name  # the config's name for this corpus (logged as the `data` param)
        self.source, self.path, self.synthetic, self.flip = source, path, synthetic, flip
        self.labeling, self.fold, self.val_per_class, self.seed = labeling, int(fold), int(val_per_class), int(seed)
        self.batch_size, self.num_workers = int(batch_size), int(num_workers)
        self.quiet = quiet
        self.classes = class_names(labeling)
        self.store: SequenceStore | None = None
        self.split: FoldSplit | None = None
        self.sets: dict[str, SequenceSet] = {}

    # ---------------------------------------------------------------------------------------- setup
    def setup(self, stage: str | None = None) -> None:
        if self.sets:
            return
        root = resolve_store(self.source, self.path, self.synthetic, self.flip, quiet=self.quiet)
        self.store = SequenceStore(root)
        sequences = self.store.sequences
        labels, kept = encode(sequences["addressee"].to_numpy(), self.labeling)
        self.rows = np.flatnonzero(kept)  # the task's rows of store.sequences
        task = sequences.iloc[self.rows].reset_index(drop=True)
        self.split = split_fold(task, labels, self.fold, self.val_per_class, self.seed, where=str(root))
        self.speaker_names = sorted(task["speaker"].unique())
        speaker_index = {name: i for i, name in enumerate(self.speaker_names)}
        info_all = {
            "slot": task["slot"].to_numpy(),
            "speaker": task["speaker"].map(speaker_index).to_numpy(),
            "utterance": task["utterance"].to_numpy(),
            "position": task["position"].to_numpy(),
            "flipped": task["flipped"].to_numpy(),
        }
        for name, part in (("train", self.split.train), ("val", self.split.val), ("test", self.split.test)):
            faces, poses = self.store.take(self.rows[part])
            self.sets[name] = SequenceSet(faces, poses, labels[part], {k: v[part] for k, v in info_all.items()})

    # ------------------------------------------------------------------------------------- loaders
    def _loader(self, name: str, shuffle: bool) -> DataLoader:
        generator = torch.Generator().manual_seed(self.seed) if shuffle else None
        return DataLoader(
            self.sets[name],
            batch_size=self.batch_size,
            shuffle=shuffle,
            generator=generator,
            collate_fn=_batch_as_is,  # type: ignore[arg-type]  # torch's stubs: a list, but __getitems__ gives a dict
            num_workers=self.num_workers,
            persistent_workers=self.num_workers > 0,
        )

    def train_dataloader(self) -> DataLoader:
        return self._loader("train", shuffle=True)

    def val_dataloader(self) -> DataLoader:
        return self._loader("val", shuffle=False)

    def test_dataloader(self) -> DataLoader:
        return self._loader("test", shuffle=False)
