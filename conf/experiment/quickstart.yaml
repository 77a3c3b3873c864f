# @package _global_
# The paper's architecture on the synthetic corpus, in under 10 minutes on a 2-core CPU.
defaults:
  - override /callbacks/stopping: none

seed: 0
trainer:
  max_epochs: 2
