# @package _global_
# Exp. 2: the paper's model (intermediate fusion) with the binary head (ADDRESSED vs NOT_ADDRESSED),
# the ten folds.
#   python train.py -m sweep=exp2
#   python -m addressee.report --sweep exp2
defaults:
  - override /head: binary
  - override /fusion: intermediate

sweep:
  name: exp2

hydra:
  sweeper:
    params:
      fold: range(10)
