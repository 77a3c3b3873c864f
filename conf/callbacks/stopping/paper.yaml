# method §7, the reference's rule: stop once val/loss has risen over the previous epoch's in `patience`
# consecutive epochs.
_target_: addressee.training.callbacks.PaperEarlyStopping
monitor: val/loss
patience: 10
