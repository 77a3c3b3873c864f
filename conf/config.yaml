# `python train.py` (method §10). Groups map one-to-one onto code, each built with hydra.utils.instantiate:
#   data      → addressee.data.datamodule.AddresseeDataModule   callbacks/*  → Lightning callbacks
#   model     → the network, five parts each a _target_ of addressee/models/blocks/ (conf/model/<part>/),
#               and its optimiser groups: paper2023 (whose parts come with fusion=, its optimisers with
#               optim=), iae, xae and XAE's ablations
#   head      → the labelling the classifier predicts               trainer → lightning.Trainer arguments
#   input     → the input transform (conf/input)                    logger  → MLFlowLogger (or none)
#   experiment → whole-setup presets;  sweep → the paper's experiments as multiruns (sweeps/)
# addressee/training/build.py puts them together.
defaults:
  - data: synthetic
  - head: three_class
  - callbacks/stopping: paper
  - callbacks/checkpoint: last
  - trainer: cpu
  - logger: mlflow
  - input: paper2023
  - _self_
  - model: paper2023
  - explain_options@evaluation.explain_args: default
  - experiment: null
  - sweep: null

fold: 0  # the held-out slot (method §7)
seed: 0

checkpoint:
  save: true  # write the tested weights as weights.pt (network only; ~350 MB with a face encoder)
  full_state: false  # also keep checkpoints/last.ckpt with optimiser state every epoch, to resume
  resume_from: null  # a checkpoints/last.ckpt (checkpoint.full_state=true) to resume from
  log_model: auto  # also log weights.pt as the run's MLflow model `model` (true/false; auto = not in a multirun or sweep)

output_dir: null  # null = Hydra's run directory

evaluation:
  explain: false  # after testing, explain the tested weights' decisions into <run>/explain, logged to the run (docs/explain.md)
  # explain_args: python -m addressee.explain's options (conf/explain_options/default.yaml)

sweep:  # set by the files in sweeps/ (python train.py -m sweep=exp1); see addressee/training/sweeps.py
  name: null  # a named sweep gets one MLflow parent run; its runs become children of it
  skip_finished: true  # a rerun skips configs that already FINISHED under the parent (resume)
  folds: null  # a list: one job trains these folds in turn and returns their mean val/loss (Optuna)
  # set by the Optuna sweeper (hydra/sweeper=optuna) for a job that is one trial of its study: the job
  # reports val/loss per epoch to it and may be pruned (docs/sweeps.md)
  study: null
  storage: null
  trial: null

hydra:
  callbacks:
    sweep:
      _target_: addressee.training.sweeps.SweepCallback
  run:
    dir: ${outputs_dir:}/runs/${now:%Y-%m-%d_%H-%M-%S}_${oc.select:fusion.name,${model.name}}_${head.name}_fold${fold}
  sweep:  # a named sweep's runs go under outputs/sweeps/<name>/, any other multirun under outputs/multirun/
    dir: ${outputs_dir:}/${multirun_dir:${sweep.name}}/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}_${oc.select:fusion.name,${model.name}}_${head.name}_fold${fold}
