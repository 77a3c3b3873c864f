"""`python -m addressee.estimate run=RUN video=VIDEO out=DIR (utterances=CSV | speaker=left|right|alone) [...]`:
a trained model on a video file or a camera, frame by frame as a robot runs it (`--help` lists every
option; docs/serving.md)."""

from __future__ import annotations

import hydra
from omegaconf import DictConfig

from addressee.config import one_line_errors  # also registers the ${outputs_dir:} resolver
from addressee.errors import exit_on_error
from addressee.paths import CONF_DIR
from addressee.serving.cli import estimate


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="estimate")
@exit_on_error
def main(cfg: DictConfig) -> None:
    estimate(cfg)


if __name__ == "__main__":
    one_line_errors("estimate")
    main()
