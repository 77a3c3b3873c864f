"""`python -m addressee.export run=RUN out=DIR [format=onnx|torchscript] [quantize=int8]`: a trained model
as a per-frame encoder, a temporal head and a whole-sequence graph for a robot's runtime (`--help`;
docs/export.md)."""

from __future__ import annotations

import hydra
from omegaconf import DictConfig

import addressee.config  # registers the ${outputs_dir:} resolver; one_line_errors
from addressee.errors import exit_on_error
from addressee.paths import CONF_DIR
from addressee.schemas import check
from addressee.serving.export_writer import export, print_manifest


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="export")
@exit_on_error
def main(cfg: DictConfig) -> None:
    check("export", cfg)
    print_manifest(export(cfg.run, cfg.out, cfg.format, cfg.quantize), cfg.out)


if __name__ == "__main__":
    addressee.config.one_line_errors("export")
    main()
