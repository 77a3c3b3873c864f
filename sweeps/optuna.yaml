# @package _global_
# Optuna (the project's sweeper, hydra/sweeper=optuna; TPE, median pruning): the two learning rates and the
# LSTM size of the paper's model, minimising the mean validation loss over three folds (each trial trains
# folds 0–2 in turn; one MLflow child run per fold, tagged with the study and trial). The study is kept in
# outputs/sweeps/optuna/optuna.db: the same command again resumes it and runs only the missing trials.
#   python train.py -m sweep=optuna
#   python train.py -m sweep=optuna hydra.sweeper.n_trials=4 sweep.folds=[0]   (a quick look)
#   make dashboard                                                              (optuna-dashboard on it)
defaults:
  - override /hydra/sweeper: optuna
  - override /hydra/sweeper/sampler: tpe
  - override /hydra/sweeper/pruner: median

sweep:
  name: optuna
  folds: [0, 1, 2]
  skip_finished: false  # every trial is new: its sampled values are its own

hydra:
  sweeper:
    direction: minimize
    storage: null  # sqlite:///<outputs>/sweeps/optuna/optuna.db; any Optuna storage URL (docs/sweeps.md)
    study_name: null  # the sweep's name
    n_trials: 20
    n_jobs: 1
    sampler:
      seed: 0
    params:
      optim.face.lr: tag(log, interval(1e-4, 1e-2))
      optim.other.lr: tag(log, interval(1e-4, 1e-2))
      model.temporal.hidden: choice(256, 512)
