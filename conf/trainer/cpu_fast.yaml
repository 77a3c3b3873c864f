# The CPU fast path: bf16 mixed precision (autocast to bfloat16, on AMX where the CPU has it; weights and
# optimiser state stay fp32). Not the paper's numerics: the paper preset (trainer=cpu) stays fp32.
defaults:
  - cpu
  - _self_

precision: bf16-mixed
