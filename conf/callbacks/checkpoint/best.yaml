# Test the weights with the lowest val/loss: a ModelCheckpoint that monitors it, and `trainer.test`
# gets its best file. Weights only: this network has 88 M parameters, optimiser state would triple it.
_target_: lightning.pytorch.callbacks.ModelCheckpoint
filename: best
monitor: val/loss
mode: min
save_weights_only: true
