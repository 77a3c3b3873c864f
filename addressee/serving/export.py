"""A trained model exported for a robot (method §13): three graphs a runtime can load without this package.

    frame_encoder.onnx   face uint8 [N, 50, 50, 3] RGB, pose float32 [N, 18, 3] → embedding [N, F]
    temporal.onnx        embeddings float32 [B, 10, F] → log-probabilities [B, C]
    sequence.onnx        faces uint8 [B, 10, 50, 50, 3], poses float32 [B, 10, 18, 3] → log-probabilities [B, C]

(or the same three as TorchScript `.pt`), with `export.json` (what they are, the classes, the parity
measured at export) and the run's `config.yaml`. The evaluation input transform (§5: resize to 160,
normalise) is inside the graphs; a model without a face (or pose) encoder takes that input and ignores
it. A streaming runtime encodes each frame once with the first and decides with the second;
`StreamingEstimator.from_run(<export folder>)` does so on ONNX Runtime.

`quantize=int8`: ONNX Runtime's dynamic quantisation of the linear layers (weights int8, activations
quantised on the fly), for CPUs: a quarter of the size, and faster where the weights' reading dominates.
"""

from __future__ import annotations

import json
import os
import shutil
import time
import warnings
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf

from addressee.data.store import FRAMES_PER_SEQUENCE
from addressee.errors import AddresseeError
from addressee.models.parts import SequenceModel, split_network
from addressee.perception.face import FACE_SIZE
from addressee.perception.keypoints import N_KEYPOINTS
from addressee.serving.model import TrainedModel, load_model

FORMATS = {"onnx": ".onnx", "torchscript": ".pt"}
GRAPHS = ("frame_encoder", "temporal", "sequence")
MANIFEST = "export.json"
OPSET = 17
#: fp32 graphs must give PyTorch's log-probabilities to this (method §13 parity)
FP32_TOLERANCE = 1e-4


def example_inputs(encoder_features: int, n: int = 2, seed: int = 0) -> dict[str, torch.Tensor]:
    """Random inputs of every graph's shapes (also the parity check's)."""
    g = torch.Generator().manual_seed(seed)
    faces = torch.randint(0, 256, (n, FRAMES_PER_SEQUENCE, FACE_SIZE, FACE_SIZE, 3), dtype=torch.uint8, generator=g)
    poses = torch.rand(n, FRAMES_PER_SEQUENCE, N_KEYPOINTS, 3, generator=g) * 2 - 1
    poses[..., 2] = poses[..., 2].abs()
    return {
        "face": faces[:, 0].contiguous(),
        "pose": poses[:, 0].contiguous(),
        "embeddings": torch.randn(n, FRAMES_PER_SEQUENCE, encoder_features, generator=g),
        "faces": faces,
        "poses": poses,
    }


GRAPH_IO = {  # graph → (input names, output name, batch axis name)
    "frame_encoder": (("face", "pose"), "embedding", "N"),
    "temporal": (("embeddings",), "log_probs", "B"),
    "sequence": (("faces", "poses"), "log_probs", "B"),
}


def _modules(model: TrainedModel) -> dict[str, torch.nn.Module]:
    encoder, temporal = split_network(model.net)
    return {"frame_encoder": encoder, "temporal": temporal, "sequence": SequenceModel(model.net).eval()}


def _write_onnx(module: torch.nn.Module, graph: str, inputs: dict, path: Path) -> None:
    names, output, axis = GRAPH_IO[graph]
    with warnings.catch_warnings(), torch.inference_mode(False), torch.no_grad():
        warnings.simplefilter("ignore")  # the TorchScript-based exporter's tracer warnings: shapes are fixed
        torch.onnx.export(
            module,
            tuple(inputs[n] for n in names),
            str(path),
            input_names=list(names),
            output_names=[output],
            dynamic_axes={**{n: {0: axis} for n in names}, output: {0: axis}},
            opset_version=OPSET,
            dynamo=False,
        )


def _write_torchscript(module: torch.nn.Module, graph: str, inputs: dict, path: Path) -> None:
    names = GRAPH_IO[graph][0]
    with warnings.catch_warnings(), torch.no_grad():
        warnings.simplefilter("ignore")
        traced = torch.jit.trace(module, tuple(inputs[n] for n in names), check_trace=False)
    traced.save(str(path))


def _quantize(path: Path) -> None:
    import logging

    from onnxruntime.quantization import QuantType, quantize_dynamic

    tmp = path.with_name(f"{path.stem}.int8{path.suffix}")
    root = logging.getLogger()
    level = root.level
    root.setLevel(logging.ERROR)  # its advice to run shape inference first: dynamic quantisation needs none
    try:
        quantize_dynamic(str(path), str(tmp), op_types_to_quantize=["MatMul", "Gemm"], weight_type=QuantType.QInt8)
    finally:
        root.setLevel(level)
    os.replace(tmp, path)


class Graph:
    """One exported graph, loaded once (ONNX Runtime, or TorchScript for `.pt`): `inputs` names what it
    takes, and a call runs it on a dict of arrays holding at least those."""

    def __init__(self, path: Path, threads: int | None = None):
        self.name = path.stem
        self.session = self.module = None
        if path.suffix == ".pt":
            self.module = torch.jit.load(str(path))
            self.inputs = list(GRAPH_IO[self.name][0])  # TorchScript keeps an unused input, ignored
        else:
            self.session = onnx_session(path, threads)
            self.inputs = [i.name for i in self.session.get_inputs()]  # ONNX drops an unused one

    def __call__(self, arrays: dict[str, np.ndarray]) -> np.ndarray:
        if self.session is None:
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


def export(source: str | Path, out: str | Path, fmt: str = "onnx", quantize: str | None = None) -> dict:
    """Export the model at `source` (as `load_model`) into `out`; returns the manifest."""
    if fmt not in FORMATS:
        raise AddresseeError("format", f"is {fmt!r}; expected onnx or torchscript")
    if quantize not in (None, "int8"):
        raise AddresseeError("quantize", f"is {quantize!r}; expected int8 or null")
    if quantize and fmt != "onnx":
        raise AddresseeError("quantize", "int8 is ONNX Runtime's quantisation: use format=onnx")
    out = Path(out)
    if out.exists() and (not out.is_dir() or (any(out.iterdir()) and not (out / MANIFEST).is_file())):
        raise AddresseeError(out, "exists and is not an earlier export; choose another out=")
    model = load_model(source)
    modules = _modules(model)
    features = modules["frame_encoder"].out_features
    inputs = example_inputs(features)
    tmp = out.with_name(f".{out.name}.tmp-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    try:
        start = time.perf_counter()
        graphs = {}
        for graph, module in modules.items():
            path = tmp / f"{graph}{FORMATS[fmt]}"
            (_write_onnx if fmt == "onnx" else _write_torchscript)(module, graph, inputs, path)
            if quantize:
                _quantize(path)
            graphs[graph] = path
        parity, graph_inputs = check_parity(modules, graphs, inputs)
        if not quantize and max(parity.values()) > FP32_TOLERANCE:
            raise AddresseeError(tmp, f"an exported graph differs from PyTorch by {max(parity.values()):.2g} (> 1e-4)")
        OmegaConf.save(model.cfg, tmp / "config.yaml", resolve=True)
        manifest = {
            "source": str(source),
            "fusion": model.net.fusion_name,
            "head": model.net.head_name,
            "classes": list(model.classes),
            "embedding_features": features,
            "format": fmt,
            "quantize": quantize,
            "opset": OPSET if fmt == "onnx" else None,
            "graphs": {g: p.name for g, p in graphs.items()},
            "inputs": graph_inputs,
            "bytes": {g: p.stat().st_size for g, p in graphs.items()},
            "max_abs_difference_vs_pytorch": parity,
            "seconds": round(time.perf_counter() - start, 2),
            "torch": torch.__version__,
        }
        (tmp / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n")
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if out.exists():
        shutil.rmtree(out)
    os.replace(tmp, out)
    return manifest


def check_parity(
    modules: dict[str, torch.nn.Module], graphs: dict[str, Path], inputs: dict
) -> tuple[dict[str, float], dict[str, list[str]]]:
    """Max |exported − PyTorch| of each graph's output on `inputs` (log-probabilities, embeddings), and
    the inputs each graph takes."""
    arrays = {k: v.numpy() for k, v in inputs.items()}
    parity, names = {}, {}
    with torch.inference_mode():
        for graph, module in modules.items():
            expected = module(*(inputs[n] for n in GRAPH_IO[graph][0])).numpy()
            loaded = Graph(graphs[graph])
            parity[graph] = float(np.abs(loaded(arrays) - expected).max())
            names[graph] = loaded.inputs
    return parity, names


def print_manifest(manifest: dict, out: str | Path) -> None:
    kind = f"{manifest['format']}{', int8' if manifest['quantize'] else ''}"
    print(f"exported {manifest['fusion']} fusion, {manifest['head']} head ({kind}) to {out} in {manifest['seconds']} s")
    for graph, name in manifest["graphs"].items():
        size = manifest["bytes"][graph] / 2**20
        diff = manifest["max_abs_difference_vs_pytorch"][graph]
        print(f"  {name:<22}{size:>9.1f} MB   max |exported − PyTorch| {diff:.2g}")


class _OnnxPart:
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
        self.head = self.manifest["head"]
        self.cfg = OmegaConf.load(self.folder / "config.yaml")
        self.source = str(folder)
        self.threads = threads
        kind = ", int8" if self.manifest.get("quantize") else ""
        self.name = f"{self.manifest['fusion']} fusion, {self.head} head (ONNX Runtime{kind})"

    def parts(self):
        graphs = self.manifest["graphs"]
        return tuple(_OnnxPart(self.folder / graphs[g], self.threads) for g in ("frame_encoder", "temporal"))


def load_export(folder: str | Path, threads: int | None = None) -> ExportedModel:
    return ExportedModel(folder, threads)
