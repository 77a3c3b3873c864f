# @package _global_
# SPEC §7 exactly: 50 epochs at most, the paper's early-stopping rule, last weights tested,
# batches of 10 sequences, 30 validation sequences per class, seed 0, both optimisers as the paper.
seed: 0
trainer:
  max_epochs: 50
stopping:
  rule: paper
  patience: 10
checkpoint:
  test_weights: last
data:
  batch_size: 10
  val_per_class: 30
  flip:
    swap_keypoints: true
