"""Train and test one Addressee Estimation model on one fold (method §10).

python train.py fusion=late head=binary fold=3
python train.py experiment=quickstart
python train.py -m sweep=exp1           # a whole experiment of the paper (sweeps/, docs/sweeps.md)
python train.py --help          # groups and options;  --cfg job  prints the composed config
"""

import math
import sys
import traceback

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, open_dict

from addressee.config import normalise_overrides, one_line_errors  # also registers the ${outputs_dir:} resolver
from addressee.errors import exit_on_error
from addressee.models.module import VAL_LOSS
from addressee.training.checks import check_outputs_dir
from addressee.training.multirun import in_multirun
from addressee.training.run import output_dir, train
from addressee.training.trial import is_pruned


def train_folds(cfg: DictConfig) -> float:
    """`sweep.folds=[0,1,2]`: train each fold in turn (one MLflow run each); their mean val/loss."""
    losses = []
    root = output_dir(cfg)
    for fold in cfg.sweep.folds:
        fold_cfg = cfg.copy()
        with open_dict(fold_cfg):
            fold_cfg.fold = int(fold)
            fold_cfg.sweep.folds = None
            fold_cfg.output_dir = str(root / f"fold{fold}")
        losses.append(train(fold_cfg)[VAL_LOSS])
    return sum(losses) / len(losses)


@hydra.main(version_base="1.3", config_path="conf", config_name="config")
@exit_on_error
def main(cfg: DictConfig) -> float:
    run = (lambda: train_folds(cfg)) if cfg.sweep.folds else (lambda: train(cfg)[VAL_LOSS])
    if not in_multirun():
        return run()  # what a sweeper (Optuna) minimises
    try:  # in a sweep, one failed run must not stop the others: it is marked FAILED and counted at the end
        return run()
    except Exception as err:
        if is_pruned(err):
            raise  # the Optuna sweeper tells its study the trial was pruned
        traceback.print_exc()
        print(f"run failed: job {HydraConfig.get().job.num} ({HydraConfig.get().job.override_dirname})")
        return math.nan


if __name__ == "__main__":
    sys.argv[1:] = normalise_overrides(sys.argv[1:])  # `+sweep=exp1`, and keys of earlier versions
    one_line_errors("train")  # a config that does not compose: one line, not Hydra's several
    if not {"--help", "-h", "--cfg", "-c", "--info", "--hydra-help"} & set(sys.argv[1:]):
        exit_on_error(check_outputs_dir)()  # before Hydra makes its run folder there
    main()
