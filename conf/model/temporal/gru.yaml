# GRU from a zero state, last frame's output (addressee/models/blocks/temporal.py)
_target_: addressee.models.blocks.temporal.GRULast
hidden: 32
