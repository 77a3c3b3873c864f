# `python train.py` (SPEC §10). Groups map one-to-one onto code:
#   data     → addressee/data/datamodule.py      fusion → addressee/models/network.py (FUSIONS)
#   head     → addressee/models/network.py        trainer → lightning.Trainer arguments
#   logger   → addressee/experiment.py            experiment → whole-setup presets
defaults:
  - data: synthetic
  - fusion: intermediate
  - head: three_class
  - trainer: cpu
  - logger: mlflow
  - _self_
  - experiment: null

fold: 0  # the held-out slot (SPEC §7)
seed: 0

optim:  # SPEC §7: SGD for the face encoder, Adam for the rest, both StepLR(40, 0.1) per epoch
  face:
    _target_: torch.optim.SGD
    _partial_: true
    lr: 1.0e-3
    momentum: 0.9
    weight_decay: 5.0e-3
  other:
    _target_: torch.optim.Adam
    _partial_: true
    lr: 1.0e-3
    weight_decay: 0.0
  scheduler:
    _target_: torch.optim.lr_scheduler.StepLR
    _partial_: true
    step_size: 40
    gamma: 0.1

stopping:
  rule: paper  # paper (10 consecutive rises over the previous epoch) | lightning (10 epochs without a new best) | none
  patience: 10

checkpoint:
  test_weights: last  # last (the paper) | best (lowest validation loss)
  save: true  # write the tested weights as weights.pt (network only; ~350 MB with a face encoder)
  full_state: false  # also keep checkpoints/last.ckpt with optimiser state every epoch, to resume
  resume_from: null  # a last.ckpt to resume from

output_dir: null  # null = Hydra's run directory

sweep:  # set by the files in sweeps/ (python train.py -m +sweep=exp1); see addressee/sweeps.py
  name: null  # a named sweep gets one MLflow parent run; its runs become children of it
  skip_finished: true  # a rerun skips configs that already FINISHED under the parent (resume)
  folds: null  # a list: one job trains these folds in turn and returns their mean val/loss (Optuna)

hydra:
  callbacks:
    sweep:
      _target_: addressee.sweeps.SweepCallback
  run:
    dir: ${outputs_dir:}/runs/${now:%Y-%m-%d_%H-%M-%S}_${fusion.name}_${head.name}_fold${fold}
  sweep:
    dir: ${outputs_dir:}/multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}_${fusion.name}_${head.name}_fold${fold}
