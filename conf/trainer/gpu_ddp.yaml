# DistributedDataParallel over the GPUs of one machine (NCCL): docs/training.md, "Several processes".
# devices: how many GPUs; the global batch stays data.batch_size (it must divide by devices).
defaults:
  - gpu
  - _self_

strategy: ddp
devices: 2
