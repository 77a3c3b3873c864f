# @package _global_
# Optuna (hydra-optuna-sweeper, TPE): the two learning rates and the LSTM size of the paper's model,
# minimising the mean validation loss over three folds (each trial trains folds 0–2 in turn; one MLflow
# child run per fold). The best trial is written to the sweep directory's optimization_results.yaml.
#   python train.py -m sweep=optuna
#   python train.py -m sweep=optuna hydra.sweeper.n_trials=4 sweep.folds=[0]   (a quick look)
defaults:
  - override /hydra/sweeper: optuna
  - override /hydra/sweeper/sampler: tpe

sweep:
  name: optuna
  folds: [0, 1, 2]

hydra:
  sweeper:
    direction: minimize
    study_name: addressee-optuna
    n_trials: 20
    n_jobs: 1
    sampler:
      seed: 0
    params:
      optim.face.lr: tag(log, interval(1e-4, 1e-2))
      optim.other.lr: tag(log, interval(1e-4, 1e-2))
      model.temporal.hidden: choice(256, 512)
