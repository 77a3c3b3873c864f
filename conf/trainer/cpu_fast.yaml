# The CPU fast path: bf16 mixed precision (autocast to bfloat16, on the AMX units where the CPU has them;
# weights and optimiser state stay fp32) and channels-last convolutions. Not the paper's numerics: the
# paper preset (trainer=cpu) stays fp32. On a CPU without fast bf16 matrix products (no AVX-512: torch then
# falls back to a scalar kernel, hundreds of times slower for some products) the run trains in fp32 and says
# so. docs/training.md#the-cpu-fast-path
defaults:
  - cpu
  - _self_

precision: bf16-mixed
bf16_where_native: true
channels_last: true
