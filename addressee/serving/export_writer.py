"""A trained model exported for a robot (method §13): three graphs a runtime can load without this package.

    frame_encoder.onnx   face uint8 [N, 50, 50, 3] RGB, pose float32 [N, 18, 3] → embedding [N, F]
    temporal.onnx        embeddings float32 [B, 10, F] → log-probabilities [B, C]
    sequence.onnx        faces uint8 [B, 10, 50, 50, 3], poses float32 [B, 10, 18, 3] → log-probabilities [B, C]

(or the same three as TorchScript `.pt`), with `export.json` (what they are, the classes, the parity
measured at export) and the run's `config.yaml`. The evaluation input transform (§5: resize to 160,
normalise) is inside the graphs; a model without a face (or pose) encoder takes that input and ignores
it. A streaming runtime encodes each frame once with the first and decides with the second;
`StreamingEstimator.from_run(<export folder>, backend="onnxruntime")` does so on ONNX Runtime, through
`runtime.py`, which loads what this module writes.

`quantize=int8`: ONNX Runtime's dynamic quantisation of the linear layers (weights int8, activations
quantised on the fly), for CPUs: a quarter of the size, and faster where the weights' reading dominates.
"""

from __future__ import annotations

import json
import time
import warnings
from pathlib import Path
from typing import cast

import numpy as np
import torch
from omegaconf import OmegaConf

from addressee.data.store import FRAMES_PER_SEQUENCE
from addressee.errors import AddresseeError
from addressee.files import atomic_dir, atomic_file
from addressee.models.loading import load_network
from addressee.models.protocol import Network
from addressee.models.split import FrameEncoder, SequenceModel, split_network
from addressee.perception.vision.face import FACE_SIZE
from addressee.perception.vision.keypoints import N_KEYPOINTS
from addressee.serving.runtime import GRAPH_IO, MANIFEST, Graph

FORMATS = {"onnx": ".onnx", "torchscript": ".pt"}
GRAPHS = ("frame_encoder", "temporal", "sequence")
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


def _modules(net: Network) -> dict[str, torch.nn.Module]:
    encoder, temporal = split_network(net)
    return {"frame_encoder": encoder, "temporal": temporal, "sequence": SequenceModel(net).eval()}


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

    root = logging.getLogger()
    level = root.level
    root.setLevel(logging.ERROR)  # its advice to run shape inference first: dynamic quantisation needs none
    try:
        with atomic_file(path) as tmp:
            quantize_dynamic(str(path), str(tmp), op_types_to_quantize=["MatMul", "Gemm"], weight_type=QuantType.QInt8)
    finally:
        root.setLevel(level)


def export(source: str | Path, out: str | Path, fmt: str = "onnx", quantize: str | None = None) -> dict:
    """Export the model at `source` (as `load_network`) into `out`; returns the manifest."""
    if fmt not in FORMATS:
        raise AddresseeError("format", f"is {fmt!r}; expected onnx or torchscript")
    if quantize not in (None, "int8"):
        raise AddresseeError("quantize", f"is {quantize!r}; expected int8 or null")
    if quantize and fmt != "onnx":
        raise AddresseeError("quantize", "int8 is ONNX Runtime's quantisation: use format=onnx")
    out = Path(out)
    if out.exists() and (not out.is_dir() or (any(out.iterdir()) and not (out / MANIFEST).is_file())):
        raise AddresseeError(out, "exists and is not an earlier export; choose another out=")
    net = load_network(source)
    modules = _modules(net)
    inputs = example_inputs(cast(FrameEncoder, modules["frame_encoder"]).out_features)
    with atomic_dir(out) as tmp:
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
            raise AddresseeError(out, f"an exported graph differs from PyTorch by {max(parity.values()):.2g} (> 1e-4)")
        assert net.run is not None  # from_run sets it
        OmegaConf.save(net.run.cfg, tmp / "config.yaml", resolve=True)
        manifest = {
            "source": str(source),
            "fusion": net.name,
            "head": net.head_name,
            "title": net.title,
            "classes": list(net.classes),
            "embedding_features": modules["frame_encoder"].out_features,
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
    title = manifest.get("title") or f"{manifest['fusion']} fusion, {manifest['head']} head"  # older manifests
    print(f"exported {title} ({kind}) to {out} in {manifest['seconds']} s")
    for graph, name in manifest["graphs"].items():
        size = manifest["bytes"][graph] / 2**20
        diff = manifest["max_abs_difference_vs_pytorch"][graph]
        print(f"  {name:<22}{size:>9.1f} MB   max |exported − PyTorch| {diff:.2g}")
