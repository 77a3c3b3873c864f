"""The LightningModule: manual optimisation with one optimiser per group of parts, as the model config
declares them (`model.optimizers`) — the 2023 paper's two (method §7), the follow-up models' one per part
(method §14)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import lightning as L
import torch
import torch.nn.functional as F
from torch import nn

from addressee.models.network import AddresseeNet, count_parameters

#: Per-epoch metric keys (method §10) this module logs; stopping rules and checkpoints monitor VAL_LOSS.
TRAIN_LOSS, VAL_LOSS, VAL_ACC = "train/loss", "val/loss", "val/acc"

OptimizerFactory = Callable[..., torch.optim.Optimizer]
SchedulerFactory = Callable[..., torch.optim.lr_scheduler.LRScheduler]


@dataclass(frozen=True)
class OptimizerGroup:
    """One optimiser (and its per-epoch scheduler) over the parameters under `parts` — network module
    names such as "face_encoder" or "fusion.merge" — or, with `parts=None`, over every parameter no other
    group takes."""

    name: str
    parts: tuple[str, ...] | None
    optimizer: OptimizerFactory
    scheduler: SchedulerFactory | None = None


class AddresseeModule(L.LightningModule):
    """`groups`: one optimiser per group of parts, each with its own per-epoch scheduler; one NLL loss, one
    backward, every optimiser steps. Every trained parameter falls in exactly one group; a group with
    nothing to train (the 2023 face group of a pose-only network) is left out. The 2023 model is the
    two-group case: SGD for the face encoder, Adam for everything else, both StepLR (method §7).

    Batches arrive as the store holds them (uint8 crops, raw poses); `transform` turns them into network
    inputs, with the online augmentation while training (method §5). Parameters under a `frozen` prefix
    (e.g. "fusion", "head") are left out of every optimiser: they keep their initial weights, as in the
    reference's late fusion (method §12, `optim=reference_late`).

    Test outputs (log-probabilities and the batch's slot/speaker/utterance/position) are kept in
    `test_outputs` for the evaluation layer to score.
    """

    def __init__(
        self,
        net: AddresseeNet,
        groups: list[OptimizerGroup],
        transform: nn.Module | None = None,
        frozen: tuple[str, ...] | list[str] = (),
    ):
        super().__init__()
        self.automatic_optimization = False  # several optimisers, one backward (method §7)
        self.net = net
        self.transform = transform if transform is not None else net.input_transform()
        if not groups:
            raise ValueError("a network needs at least one optimiser group")
        self.groups = groups
        self.frozen = tuple(f"{name}." for name in frozen)  # module names → parameter-name prefixes
        self.n_params = count_parameters(net)
        self.test_outputs: list[dict[str, torch.Tensor]] = []

    def forward(self, faces: torch.Tensor | None, poses: torch.Tensor | None) -> torch.Tensor:
        return self.net(faces, poses)

    def _inputs(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor | None, torch.Tensor | None]:
        """The batch's store tensors through the input transform; a modality the network lacks is None."""
        faces, poses = self.transform(batch["faces"], batch["poses"])
        return faces, (poses if self.net.pose_encoder is not None else None)

    # ------------------------------------------------------------------------------------ optimisers
    def configure_optimizers(self) -> Any:
        trained = [(n, p) for n, p in self.net.named_parameters() if not n.startswith(self.frozen)]
        owner: dict[str, str] = {}  # parameter name → the group that names its part
        for group in self.groups:
            prefixes = tuple(f"{part}." for part in group.parts or ())
            for n, _ in trained:
                if prefixes and n.startswith(prefixes):
                    if n in owner:
                        raise ValueError(f"parameter {n} is in two optimiser groups, {owner[n]} and {group.name}")
                    owner[n] = group.name
        rest = next((g.name for g in self.groups if g.parts is None), None)  # takes every unnamed parameter
        unowned = [n for n, _ in trained if n not in owner]
        if unowned and rest is None:
            raise ValueError(f"parameters {unowned[:3]}… are in no optimiser group: add their part to one")
        chosen = [(g, [p for n, p in trained if owner.get(n, rest) == g.name]) for g in self.groups]
        # a group with nothing to train (the 2023 face optimiser of a pose-only network) is left out
        chosen = [(g, params) for g, params in chosen if params]
        optimizers = [g.optimizer(params) for g, params in chosen]
        schedulers = [g.scheduler(opt) for (g, _), opt in zip(chosen, optimizers, strict=True) if g.scheduler]
        return (optimizers, schedulers) if schedulers else optimizers

    def _as_list(self, x) -> list:
        if x is None:
            return []
        return list(x) if isinstance(x, list | tuple) else [x]

    # ---------------------------------------------------------------------------------------- steps
    def training_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> torch.Tensor:
        optimizers = self._as_list(self.optimizers())
        for opt in optimizers:
            opt.zero_grad()
        loss = F.nll_loss(self(*self._inputs(batch)), batch["label"])
        self.manual_backward(loss)
        for opt in optimizers:
            opt.step()
        self.log(TRAIN_LOSS, loss, on_step=False, on_epoch=True, batch_size=len(batch["label"]), sync_dist=True)
        return loss

    def on_train_epoch_end(self) -> None:
        for scheduler in self._as_list(self.lr_schedulers()):
            scheduler.step()  # method §7: StepLR per epoch

    def validation_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> None:
        log_probs = self(*self._inputs(batch))
        n = len(batch["label"])
        # sync_dist: with several processes, the global mean over ranks (what stopping and checkpoints see)
        loss = F.nll_loss(log_probs, batch["label"])
        self.log(VAL_LOSS, loss, on_epoch=True, batch_size=n, prog_bar=True, sync_dist=True)
        accuracy = (log_probs.argmax(dim=1) == batch["label"]).float().mean()
        self.log(VAL_ACC, accuracy, on_epoch=True, batch_size=n, prog_bar=True, sync_dist=True)

    def on_test_epoch_start(self) -> None:
        self.test_outputs = []

    def test_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> None:
        log_probs = self(*self._inputs(batch)).float()
        keep = ("index", "label", "slot", "speaker", "utterance", "position")
        self.test_outputs.append({"log_probs": log_probs.cpu(), **{k: batch[k].cpu() for k in keep}})
