"""`python -m addressee.explain run=RUN [out=DIR] [fold=K] [data overrides]`: which modality, which frames,
which joints and which pixels decided each test sequence of a trained run (`--help`; docs/explain.md).

RUN is a run folder, `runs:/<run_id>` or `models:/<name>/<version>`. The work is
`addressee.evaluation.explanations.explain_network`; this loads the model and finds the MLflow run to
log to (`log=auto`: where the run is known to MLflow)."""

from __future__ import annotations

from pathlib import Path

import hydra
from omegaconf import DictConfig

import addressee.config  # registers the ${outputs_dir:} resolver; one_line_errors
from addressee import tracking
from addressee.errors import AddresseeError, exit_on_error
from addressee.evaluation.explanations import explain_network
from addressee.models.loading import load_network
from addressee.models.protocol import TrainedRun
from addressee.models.registry import logged_model
from addressee.paths import CONF_DIR
from addressee.schemas import check
from addressee.training.journal import read_run_record


def explain(cfg: DictConfig) -> dict:
    check("explain", cfg)
    net = load_network(cfg.run, cfg.tracking_uri)
    assert net.run is not None  # the loader always says where the network came from
    out = Path(cfg.out) if cfg.out else net.run.folder / "explain"
    return explain_network(net, net.run.cfg, cfg, out, net.title, mlflow_target(cfg, net.run))


def mlflow_target(cfg: DictConfig, run: TrainedRun) -> tuple[str, str] | None:
    """(tracking URI, run id) to log to, or None. `log`: auto logs where the run is known to MLflow (a
    runs:/ or models:/ source, or a run folder whose run.json names its run); true insists; false never."""
    option = cfg.log
    if option is False:
        return None
    uri = cfg.tracking_uri or tracking.resolve_uri()
    source = str(cfg.run)
    record = read_run_record(run.folder)
    run_id = None
    if source.startswith("runs:/"):
        run_id = source.removeprefix("runs:/").split("/")[0]
    elif source.startswith("models:/"):
        from mlflow import MlflowClient

        run_id = logged_model(MlflowClient(uri), source).source_run_id
    elif record is not None:
        run_id, uri = record["run_id"], cfg.tracking_uri or record["tracking_uri"]
    if run_id is None and option is True:
        raise AddresseeError(cfg.run, "names no MLflow run (no run.json in the run folder); log=true cannot log")
    return (uri, run_id) if run_id else None


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="explain")
@exit_on_error
def main(cfg: DictConfig) -> None:
    explain(cfg)


if __name__ == "__main__":
    addressee.config.one_line_errors("explain")
    main()
