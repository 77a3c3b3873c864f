"""An export folder at run time (`python -m addressee.export` writes it): each graph loaded once, on ONNX
Runtime (or TorchScript for `.pt`), and the folder as the streaming estimator uses a model
(`StreamingEstimator.from_run(<export folder>, backend="onnxruntime")`). Nothing here writes."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch
from omegaconf import OmegaConf

from addressee.errors import AddresseeError

if TYPE_CHECKING:
    import onnxruntime as ort

MANIFEST = "export.json"

GRAPH_IO = {  # graph → (input names, output name, batch axis name)
    "frame_encoder": (("face", "pose"), "embedding", "N"),
    "temporal": (("embeddings",), "log_probs", "B"),
    "sequence": (("faces", "poses"), "log_probs", "B"),
}


class Graph:
    """One exported graph, loaded once (ONNX Runtime, or TorchScript for `.pt`): `inputs` names what it
    takes, and a call runs it on a dict of arrays holding at least those."""

    def __init__(self, path: Path, threads: int | None = None):
        self.name = path.stem
        self.session: ort.InferenceSession | None = None
        self.module: torch.jit.ScriptModule | None = None
        if path.suffix == ".pt":
            self.module = torch.jit.load(str(path))
            self.inputs = list(GRAPH_IO[self.name][0])  # TorchScript keeps an unused input, ignored
        else:
            self.session = onnx_session(path, threads)
            self.inputs = [i.name for i in self.session.get_inputs()]  # ONNX drops an unused one

    def __call__(self, arrays: dict[str, np.ndarray]) -> np.ndarray:
        if self.session is None:
            assert self.module is not None  # a .pt graph: loaded as TorchScript instead of a session
            with torch.no_grad():
                return self.module(*(torch.from_numpy(arrays[n]) for n in self.inputs)).numpy()
        return self.session.run(None, {n: arrays[n] for n in self.inputs})[0]


def run_graph(path: Path, inputs: dict[str, np.ndarray]) -> np.ndarray:
    """One exported graph on the inputs it names."""
    return Graph(path)(inputs)


def onnx_session(path: Path, threads: int | None = None):
    import onnxruntime as ort

    options = ort.SessionOptions()
    if threads:
        options.intra_op_num_threads = threads
    return ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])


class OnnxPart:
    """One exported graph as a stream calls it: torch tensors in, a torch tensor out."""

    def __init__(self, path: Path, threads: int | None = None):
        self.graph = Graph(path, threads)

    def __call__(self, *tensors: torch.Tensor) -> torch.Tensor:
        feeds = {n: t.numpy() for n, t in zip(GRAPH_IO[self.graph.name][0], tensors, strict=True)}
        return torch.from_numpy(self.graph(feeds))


class ExportedModel:
    """An ONNX export folder as the streaming estimator uses a trained model (ONNX Runtime backend)."""

    def __init__(self, folder: str | Path, threads: int | None = None):
        self.folder = Path(folder)
        manifest_path = self.folder / MANIFEST
        if not manifest_path.is_file():
            raise AddresseeError(
                self.folder, "is not an export folder (no export.json): export it with python -m addressee.export"
            )
        try:
            self.manifest = json.loads(manifest_path.read_text())
        except json.JSONDecodeError as err:
            raise AddresseeError(manifest_path, f"is not readable JSON ({err})") from None
        if self.manifest.get("format") != "onnx":
            raise AddresseeError(self.folder, "holds a TorchScript export; backend=onnxruntime needs format=onnx")
        self.classes = tuple(self.manifest["classes"])
        self.head_name = self.manifest["head"]
        self.cfg = OmegaConf.load(self.folder / "config.yaml")
        self.source = str(folder)
        self.threads = threads
        kind = ", int8" if self.manifest.get("quantize") else ""
        title = self.manifest.get("title") or f"{self.manifest['fusion']} fusion, {self.head_name} head"
        self.title = f"{title} (ONNX Runtime{kind})"

    def parts(self) -> tuple[OnnxPart, ...]:
        graphs = self.manifest["graphs"]
        return tuple(OnnxPart(self.folder / graphs[g], self.threads) for g in ("frame_encoder", "temporal"))
