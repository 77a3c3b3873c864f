"""Third-party output a user of this project cannot act on, filtered where every trainer is built.

- Lightning's "💡 Tip" lines advertise its cloud logger (litlogger) and model registry (litmodels) on every
  Trainer: this project logs to MLflow, on purpose.
- torch 2.13 deprecates `LeafSpec`, which Lightning 2.6 still uses inside its own pytree helper: a warning
  about Lightning's code, raised on every fit, that no setting of ours changes.
- MLflow's advice to the author of a model class, pass a file, not an object, as `python_model`, logged
  when the project's own model class is logged (models/mlflow_model.py, which also skips MLflow's look
  for type hints on its `predict`: its signature is given), and the progress bars of the instant
  downloads that logging does (`MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR`, unless the user set it).

Warnings that are the user's concern (a logging interval longer than an epoch, a dataloader with few
workers, a failed MLflow call) are untouched. tests/test_quiet.py holds a short training's output to that."""

from __future__ import annotations

import logging
import os
import warnings

#: Start of the advertisement lines Lightning logs through its rank-zero logger.
ADVERTISEMENT = "💡 Tip:"
#: Lightning's use of torch's deprecated pytree leaf class (lightning/pytorch/utilities/_pytree.py).
LIGHTNING_PYTREE = r"`isinstance\(treespec, LeafSpec\)` is deprecated"
#: The start of MLflow's log line about pickling the model object (logger `mlflow.pyfunc`).
MODEL_OBJECT = "Passing a Python object as `python_model`"
#: The loggers those lines come through: Lightning's rank-zero one (whichever of its two packages was
#: imported last logs them) and MLflow's pyfunc one.
NOISY_LOGGERS = ("lightning.pytorch.utilities.rank_zero", "lightning.fabric.utilities.rank_zero", "mlflow.pyfunc")


class _NoAdvertisement(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        return not str(record.msg).startswith((ADVERTISEMENT, MODEL_OBJECT))


def quiet_third_party() -> None:
    """Drop the noise above (idempotent)."""
    for name in NOISY_LOGGERS:
        logger = logging.getLogger(name)
        if not any(isinstance(f, _NoAdvertisement) for f in logger.filters):
            logger.addFilter(_NoAdvertisement())
    warnings.filterwarnings("ignore", message=LIGHTNING_PYTREE)
    os.environ.setdefault("MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR", "false")
