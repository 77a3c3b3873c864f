"""`python -m addressee.preprocess corpus.root=DIR output=STORE [overrides]` (`--help` lists the options)."""

from __future__ import annotations

import hydra
from omegaconf import DictConfig

from addressee.config import one_line_errors  # also registers the ${outputs_dir:} resolver
from addressee.errors import exit_on_error
from addressee.paths import CONF_DIR
from addressee.preprocess.pipeline import preprocess, print_summary


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="preprocess")
@exit_on_error
def main(cfg: DictConfig) -> None:
    summary = preprocess(cfg)
    print_summary(summary, cfg.output)


if __name__ == "__main__":
    one_line_errors("preprocess")
    main()
