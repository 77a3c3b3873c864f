"""Training callbacks of the paper's protocol (method §7), built from conf/callbacks/."""

from __future__ import annotations

import lightning as L

from addressee.models.module import VAL_LOSS


class PaperEarlyStopping(L.Callback):
    """method §7, the reference's rule: stop once the validation loss has risen over the *previous*
    epoch's in `patience` consecutive epochs (Lightning's EarlyStopping counts epochs without a new
    best instead — offered as `callbacks/stopping=lightning`)."""

    def __init__(self, monitor: str = VAL_LOSS, patience: int = 10):
        self.monitor, self.patience = monitor, patience
        self.previous: float | None = None
        self.rises = 0

    def on_validation_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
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
