"""The LightningModule: manual optimisation with the paper's two optimisers (SPEC §7)."""

from __future__ import annotations

from collections.abc import Callable

import lightning as L
import torch
import torch.nn.functional as F
from torch import nn

from addressee.models.network import AddresseeNet, count_parameters

OptimizerFactory = Callable[..., torch.optim.Optimizer]
SchedulerFactory = Callable[..., torch.optim.lr_scheduler.LRScheduler]


class AddresseeModule(L.LightningModule):
    """SGD for the face encoder, Adam for everything else; one NLL loss, one backward, both step;
    both learning rates stepped per epoch (StepLR). A network without a face encoder uses Adam only.

    Test outputs (log-probabilities and the batch's slot/speaker/utterance/position) are kept in
    `test_outputs` for the evaluation layer to score.
    """

    def __init__(
        self,
        net: AddresseeNet,
        face_optimizer: OptimizerFactory,
        other_optimizer: OptimizerFactory,
        scheduler: SchedulerFactory | None = None,
    ):
        super().__init__()
        self.automatic_optimization = False  # two optimisers, one backward (SPEC §7)
        self.net = net
        self.face_optimizer, self.other_optimizer, self.scheduler = face_optimizer, other_optimizer, scheduler
        self.n_params = count_parameters(net)
        self.test_outputs: list[dict[str, torch.Tensor]] = []

    def forward(self, faces: torch.Tensor | None, poses: torch.Tensor | None) -> torch.Tensor:
        return self.net(faces, poses)

    def _inputs(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor | None, torch.Tensor | None]:
        faces = batch["faces"] if self.net.face_encoder is not None else None
        poses = batch["poses"] if self.net.pose_encoder is not None else None
        return faces, poses

    # ------------------------------------------------------------------------------------ optimisers
    def configure_optimizers(self):
        face = list(self.net.face_encoder.parameters()) if self.net.face_encoder is not None else []
        face_ids = {id(p) for p in face}
        other = [p for p in self.net.parameters() if id(p) not in face_ids]
        optimizers = ([self.face_optimizer(face)] if face else []) + [self.other_optimizer(other)]
        if self.scheduler is None:
            return optimizers
        return optimizers, [self.scheduler(opt) for opt in optimizers]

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
        self.log("train/loss", loss, on_step=False, on_epoch=True, batch_size=len(batch["label"]))
        return loss

    def on_train_epoch_end(self) -> None:
        for scheduler in self._as_list(self.lr_schedulers()):
            scheduler.step()  # SPEC §7: StepLR per epoch

    def validation_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> None:
        log_probs = self(*self._inputs(batch))
        n = len(batch["label"])
        self.log("val/loss", F.nll_loss(log_probs, batch["label"]), on_epoch=True, batch_size=n, prog_bar=True)
        accuracy = (log_probs.argmax(dim=1) == batch["label"]).float().mean()
        self.log("val/acc", accuracy, on_epoch=True, batch_size=n, prog_bar=True)

    def on_test_epoch_start(self) -> None:
        self.test_outputs = []

    def test_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> None:
        log_probs = self(*self._inputs(batch)).float()
        keep = ("label", "slot", "speaker", "utterance", "position")
        self.test_outputs.append({"log_probs": log_probs.cpu(), **{k: batch[k].cpu() for k in keep}})


class PaperEarlyStopping(L.Callback):
    """SPEC §7, the reference's rule: stop once the validation loss has risen over the *previous*
    epoch's in `patience` consecutive epochs (Lightning's EarlyStopping counts epochs without a new
    best instead — offered as `stopping.rule=lightning`)."""

    def __init__(self, monitor: str = "val/loss", patience: int = 10):
        self.monitor, self.patience = monitor, patience
        self.previous: float | None = None
        self.rises = 0

    def on_validation_end(self, trainer: L.Trainer, pl_module: nn.Module) -> None:
        if trainer.sanity_checking or self.monitor not in trainer.callback_metrics:
            return
        current = float(trainer.callback_metrics[self.monitor])
        self.rises = self.rises + 1 if self.previous is not None and current > self.previous else 0
        self.previous = current
        if self.rises >= self.patience:
            trainer.should_stop = True

    def state_dict(self) -> dict:
        return {"previous": self.previous, "rises": self.rises}

    def load_state_dict(self, state: dict) -> None:
        self.previous, self.rises = state["previous"], state["rises"]
