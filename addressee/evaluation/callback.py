"""At the end of testing: score the predictions, log the metrics, write and log the artifacts."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, cast

import lightning as L
import matplotlib
import numpy as np
import torch

from addressee.evaluation.keys import TEST_SEQUENCES
from addressee.evaluation.metrics import confusion, predictions_table, score, vote

if TYPE_CHECKING:
    from addressee.models.module import AddresseeModule

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def plot_confusion(matrices: dict[str, np.ndarray], classes: tuple[str, ...], path: Path, title: str) -> None:
    fig, axes = plt.subplots(1, len(matrices), figsize=(4.2 * len(matrices), 3.8))
    for ax, (name, matrix) in zip(np.atleast_1d(axes), matrices.items(), strict=True):
        totals = matrix.sum(axis=1, keepdims=True).clip(min=1)
        ax.imshow(matrix / totals, cmap="Blues", vmin=0, vmax=1)
        for i in range(len(classes)):
            for j in range(len(classes)):
                share = matrix[i, j] / totals[i, 0]
                ax.text(
                    j,
                    i,
                    f"{matrix[i, j]}\n{share:.0%}",
                    ha="center",
                    va="center",
                    color="white" if share > 0.5 else "black",
                )
        ax.set_xticks(range(len(classes)), classes, fontsize=8)
        ax.set_yticks(range(len(classes)), classes, fontsize=8)
        ax.set_xlabel("predicted")
        ax.set_ylabel("true")
        ax.set_title(name)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def gathered(trainer: L.Trainer, pl_module: L.LightningModule, outputs: list[dict]) -> dict[str, torch.Tensor]:
    """Every test sequence's outputs, once each, in test-set order — on every rank.

    With several processes each rank saw a share of the test set, and Lightning's distributed sampler
    pads the shares to one length by repeating sequences: the shares are gathered from all ranks, the
    repeats dropped (by the sequence's index in the test set) and the rest sorted back into order, so that
    the table and its scores are exactly those of one process."""
    local = {k: torch.cat([o[k] for o in outputs]) for k in outputs[0]}
    if trainer.world_size > 1:
        # [world, n_local, ...]: the shares are padded to one length; a dict gathered is a dict
        everything = cast(dict[str, torch.Tensor], pl_module.all_gather(local))
        local = {k: v.flatten(0, 1).cpu() for k, v in everything.items()}
    index = local["index"]
    unique, first = np.unique(index.numpy(), return_index=True)  # sorted, and the first of any repeat
    keep = torch.from_numpy(first)
    expected = len(trainer.datamodule.sets["test"])  # type: ignore[attr-defined]  # Lightning sets it at fit/test
    whole = trainer.limit_test_batches in (1.0, None)  # limit_test_batches tests a part, on purpose
    if whole and len(unique) != expected:
        raise RuntimeError(f"testing saw {len(unique)} of the test set's {expected} sequences")
    return {k: v[keep] for k, v in local.items() if k != "index"}


class TestEvaluation(L.Callback):
    """Scores the LightningModule's `test_outputs` (method §8), logs them under the method §10 keys and
    writes `predictions.csv` and `confusion.png` into `out_dir` (logged as artifacts by the training run)."""

    def __init__(self, out_dir: str | Path):
        self.out_dir = Path(out_dir)
        self.scores: dict[str, float] = {}
        self.artifacts: list[Path] = []

    def on_test_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        module = cast("AddresseeModule", pl_module)  # the run's module: training/build.py attaches this callback
        outputs = gathered(trainer, module, module.test_outputs)
        dm = trainer.datamodule  # type: ignore[attr-defined]  # Lightning sets it at fit/test, its stubs lack it
        classes = module.net.classes
        log_probs = outputs.pop("log_probs")
        table = predictions_table(log_probs, outputs, classes, dm.store.slot_names, dm.speaker_names)
        self.scores = {**score(table, classes), TEST_SEQUENCES: float(len(table))}  # the fold's size, for weighting
        module.log_dict(self.scores, sync_dist=True)  # the same on every rank: the mean is the value
        if not trainer.is_global_zero:  # one process writes; the others scored the same table
            return
        self.out_dir.mkdir(parents=True, exist_ok=True)
        csv = self.out_dir / "predictions.csv"
        table.to_csv(csv, index=False, float_format="%.6f")
        png = self.out_dir / "confusion.png"
        utterances = vote(table, classes)
        matrices = {
            "sequences": confusion(table["label"], table["prediction"], classes),
            "utterances (vote)": confusion(utterances["label"], utterances["prediction"], classes),
        }
        net = module.net
        plot_confusion(matrices, classes, png, f"{net.title}, fold {dm.fold}")
        self.artifacts = [csv, png]
