# Two CPU processes (DistributedDataParallel over gloo) on one machine: docs/training.md, "Several processes".
# The global batch stays data.batch_size (each process takes its share), so the learning rate is unchanged.
defaults:
  - cpu
  - _self_

strategy: ddp
devices: 2
