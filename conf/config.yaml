# Top-level config of `python train.py` and `python -m addressee.data` (SPEC §10).
defaults:
  - data: synthetic
  - _self_

fold: 0  # the held-out slot (SPEC §7)
seed: 0
