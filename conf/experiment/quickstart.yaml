# @package _global_
# The paper's architecture on the synthetic corpus, in about 5 minutes on a 2-core CPU: 2 epochs on the
# CPU fast path (bf16 mixed precision, channels-last; trainer=cpu for the paper's fp32 numerics).
defaults:
  - override /callbacks/stopping: none
  - override /trainer: cpu_fast

seed: 0
trainer:
  max_epochs: 2
