# @package _global_
# The follow-up paper's protocol for XAE (method §14): the ten folds × five runs (seeds 0–4), each run with
# XAE's own batch, epochs, optimisers and no validation set (conf/model/xae.yaml).
#   python train.py -m sweep=xae_protocol                      (another model: add model=iae)
#   python -m addressee.report --sweep xae_protocol
defaults:
  - override /model: xae

sweep:
  name: xae_protocol

hydra:
  sweep:
    subdir: ${hydra.job.num}_${model.name}_fold${fold}_seed${seed}
  sweeper:
    params:
      seed: range(5)
      fold: range(10)
