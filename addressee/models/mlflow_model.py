"""A trained network as an MLflow model (`mlflow.pyfunc`): what a training run logs with
`checkpoint.log_model` (docs/training.md, "Trained models in MLflow").

The model's own artifacts are the run folder's two files, `config.yaml` and `weights.pt`, so that
`addressee.models.registry.model_folder` (and serving through it) needs nothing else from the MLflow model:

    <logged model>/MLmodel, python_model.pkl, requirements.txt, …
    <logged model>/artifacts/config.yaml     the run's resolved config
    <logged model>/artifacts/weights.pt      the network's state_dict

Loaded with `mlflow.pyfunc.load_model`, it maps the store's tensors (faces uint8 [B, 10, 50, 50, 3] RGB,
poses float32 [B, 10, 18, 3]) to class probabilities, one `prob_<CLASS>` column per class. Loading it
needs this package installed (the class below is pickled by reference).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import mlflow
import numpy as np
import pandas as pd
import torch
from mlflow.models import ModelSignature
from mlflow.pyfunc import PythonModel
from mlflow.types import Schema, TensorSpec

from addressee.errors import AddresseeError
from addressee.models.loading import load_network
from addressee.models.protocol import Network
from addressee.models.registry import MODEL_FILES, MODEL_NAME

T, FACE, KEYPOINTS = 10, 50, 18  # frames per sequence (method §3.7), crop side, COCO-18 keypoints


def network_from_artifacts(config: str | Path, weights: str | Path) -> Network:
    """The logged model's artifacts `config.yaml` and `weights.pt` (one folder) → its network."""
    folder = Path(config).parent
    if Path(weights).parent != folder:
        raise AddresseeError(weights, f"is not beside {config}: a logged model keeps both in one folder")
    return load_network(folder)


def probabilities(net: Network, faces: np.ndarray, poses: np.ndarray) -> pd.DataFrame:
    """faces uint8 [B, 10, 50, 50, 3], poses float32 [B, 10, 18, 3] → one `prob_<CLASS>` column per class,
    through the evaluation input transform (method §5: resize, normalise; no augmentation)."""
    transform = net.eval_transform()
    with torch.inference_mode():
        x_faces, x_poses = transform(torch.as_tensor(np.asarray(faces, np.uint8)), torch.as_tensor(poses).float())
        log_probs = net(x_faces, x_poses if net.pose_encoder is not None else None)
    return pd.DataFrame(log_probs.exp().numpy(), columns=[f"prob_{name}" for name in net.classes])


class AddresseeModel(PythonModel):
    """The pyfunc model: rebuilds the network from its artifacts `config` and `weights`."""

    # MLflow's PythonModel looks for type hints on `predict` (its data validation) as the class is made and,
    # finding none, prints advice on every training run, under its own "once" filter that no filter of ours
    # overrides. The logged model carries its signature instead (`signature`): the look is skipped.
    _skip_type_hint_validation = True

    def load_context(self, context) -> None:
        self.net = network_from_artifacts(context.artifacts["config"], context.artifacts["weights"])

    def predict(self, context, model_input, params=None) -> pd.DataFrame:
        """`model_input`: a dict (or a DataFrame, one sequence a row) with `faces` and `poses`."""
        if isinstance(model_input, pd.DataFrame):
            faces = np.stack([np.asarray(f, np.uint8) for f in model_input["faces"]])
            poses = np.stack([np.asarray(p, np.float32) for p in model_input["poses"]])
        else:
            faces, poses = model_input["faces"], model_input["poses"]
        return probabilities(self.net, faces, poses)


def signature(net: Network) -> ModelSignature:
    """What the UI shows of the model: its inputs' names, dtypes and shapes, and its output columns.

    No input example is logged: one blank sequence is 2.3 MB of JSON as MLflow writes it (more than a
    pose-only model's weights), and a real one would put a participant's face into the model's metadata."""
    inputs = Schema(
        [
            TensorSpec(np.dtype(np.uint8), (-1, T, FACE, FACE, 3), "faces"),
            TensorSpec(np.dtype(np.float32), (-1, T, KEYPOINTS, 3), "poses"),
        ]
    )
    blank = probabilities(net, np.zeros((1, T, FACE, FACE, 3), np.uint8), np.zeros((1, T, KEYPOINTS, 3), np.float32))
    return ModelSignature(inputs, mlflow.models.infer_signature(blank).inputs)


def requirements() -> list[str]:
    """Pinned here rather than inferred: inference loads the model in a subprocess (tens of seconds)."""
    import cloudpickle

    return [f"torch=={torch.__version__.split('+')[0]}", f"cloudpickle=={cloudpickle.__version__}", "omegaconf"]


def log_model(client: mlflow.MlflowClient, run_id: str, folder: Path, net: Network) -> str:
    """Log the run folder's `config.yaml` + `weights.pt` as the MLflow model `model` of run `run_id`;
    returns its `models:/<model_id>` URI.

    `mlflow.pyfunc.log_model` logs into the fluent API's active run, while the Lightning logger drives
    the run through `client`: the run is made active on the client's URI for the call and left in the
    status it had (Lightning's teardown has already ended it FINISHED; a failure later marks it FAILED)."""
    status = client.get_run(run_id).info.status
    mlflow.set_tracking_uri(client.tracking_uri)  # the global URI, as the Lightning logger sets it too
    mlflow.start_run(run_id=run_id, nested=True, log_system_metrics=False)  # nested: a caller's run may be active
    try:
        with warnings.catch_warnings():  # MLflow's advice for models it cannot see into: the signature is given
            warnings.filterwarnings("ignore", ".*Add type hints to the `predict` method", UserWarning)
            warnings.filterwarnings("ignore", ".*An input example was not provided", UserWarning)
            info = mlflow.pyfunc.log_model(
                name=MODEL_NAME,
                python_model=AddresseeModel(),
                artifacts={Path(f).stem: str(folder / f) for f in MODEL_FILES},
                signature=signature(net),
                pip_requirements=requirements(),
            )
    finally:
        mlflow.end_run(status=status)
    return f"models:/{info.model_id}"
