# One CUDA GPU, bf16 mixed precision
defaults:
  - cpu
  - _self_

accelerator: gpu
precision: bf16-mixed
deterministic: false  # cuDNN LSTMs are not bit-deterministic
channels_last: true  # the face CNN's convolutions in channels-last memory format (tensor cores' layout)
