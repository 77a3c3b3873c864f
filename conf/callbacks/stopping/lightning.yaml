# Lightning's rule: stop after `patience` epochs without a new best val/loss.
_target_: lightning.pytorch.callbacks.EarlyStopping
monitor: val/loss
mode: min
patience: 10
