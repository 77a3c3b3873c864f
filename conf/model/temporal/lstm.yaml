# LSTM over the frames, the last step's output, Linear(hidden → out) (addressee/models/blocks/temporal.py)
_target_: addressee.models.blocks.temporal.LSTMLast
hidden: 512
out: 128
