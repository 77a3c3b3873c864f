# @package _global_
# method §7 exactly: 50 epochs at most, the paper's early-stopping rule, last weights tested,
# batches of 10 sequences, 30 validation sequences per class, seed 0, both optimisers as the paper.
defaults:
  - override /optim: paper
  - override /callbacks/stopping: paper
  - override /callbacks/checkpoint: last

seed: 0
trainer:
  max_epochs: 50
data:
  batch_size: 10
  val_per_class: 30
  flip:
    swap_keypoints: true
