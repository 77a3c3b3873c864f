# @package _global_
# The follow-up paper's protocol for XAE (method §14): the ten folds × five runs (seeds 0–4), each run with
# XAE's own batch, epochs, optimisers and no validation set (conf/model/xae.yaml).
#   python train.py -m sweep=xae_protocol                      (another model: add model=iae)
#   python -m addressee.report --sweep xae_protocol
# Two runs at once, one CPU thread each (joblib's workers get cpu_count // n_jobs threads): on a 2-core CPU
# that trains ≈ 1.5× the sequences per second of one run on both cores, because XAE's small matrices keep
# one core busy but not two (docs/benchmarks.md). On a bigger machine raise hydra.launcher.n_jobs; on a
# cluster use hydra/launcher=slurm.
defaults:
  - override /model: xae
  - override /hydra/launcher: joblib

sweep:
  name: xae_protocol

hydra:
  sweep:
    subdir: ${hydra.job.num}_${model.name}_fold${fold}_seed${seed}
  launcher:
    n_jobs: 2
  sweeper:
    params:
      seed: range(5)
      fold: range(10)
