# The CPU fast path: bf16 mixed precision (autocast to bfloat16, on the AMX units where the CPU has them;
# weights and optimiser state stay fp32) and channels-last convolutions. Not the paper's numerics: the
# paper preset (trainer=cpu) stays fp32. docs/training.md#the-cpu-fast-path
defaults:
  - cpu
  - _self_

precision: bf16-mixed
channels_last: true
