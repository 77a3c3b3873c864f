"""Train and test one Addressee Estimation model on one fold (SPEC §10).

python train.py fusion=late head=binary fold=3
python train.py experiment=quickstart
python train.py --help          # groups and options;  --cfg job  prints the composed config
"""

import hydra
from omegaconf import DictConfig

import addressee.config  # noqa: F401  (registers the ${outputs_dir:} resolver)
from addressee.errors import exit_on_error
from addressee.experiment import train


@hydra.main(version_base="1.3", config_path="conf", config_name="config")
@exit_on_error
def main(cfg: DictConfig) -> float:
    scores = train(cfg)
    return scores["val/loss"]  # what a sweeper (Optuna) minimises


if __name__ == "__main__":
    main()
