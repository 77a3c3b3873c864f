"""Export for robots: each graph against PyTorch for every fusion × head, on random and on real
(store) inputs; int8; TorchScript; the ONNX Runtime backend of the streaming estimator; bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from launcher import run_python

from addressee.data.store import SequenceStore
from addressee.errors import AddresseeError
from addressee.models.loading import load_network, untrained_run
from addressee.models.split import SequenceModel, split_network
from addressee.serving import StreamingEstimator
from addressee.serving.export_writer import example_inputs, export
from addressee.serving.runtime import run_graph

IMAGE_SIZE = 64  # the same graphs as at 160, a fraction of the size


def make_run(folder, fusion, head="three_class", seed=0):
    """A seeded random run folder, and its network as loaded back (`fusion` may name a composed model)."""
    if fusion in ("xae", "iae"):
        run = untrained_run(folder, head=head, seed=seed, model=fusion)
        return run, load_network(run)
    run = untrained_run(folder, fusion, head, image_size=IMAGE_SIZE, seed=seed)
    return run, load_network(run)


def real_inputs(store_path, n: int = 6) -> dict[str, np.ndarray]:
    """`n` real sequences of the tiny store, and their frames."""
    faces, poses = SequenceStore(store_path).take(np.arange(n))
    faces, poses = np.ascontiguousarray(faces), np.ascontiguousarray(poses, dtype=np.float32)
    return {"faces": faces, "poses": poses, "face": faces[:, 3].copy(), "pose": poses[:, 3].copy()}


@pytest.mark.slow
@pytest.mark.parametrize("head", ["three_class", "binary"])
@pytest.mark.parametrize("fusion", ["intermediate", "late", "face", "pose", "xae", "iae"])
def test_onnx_graphs_equal_pytorch(tmp_path, tiny_store, fusion, head):
    run, net = make_run(tmp_path / "run", fusion, head)
    manifest = export(run, tmp_path / "export")
    out = tmp_path / "export"
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["frame_encoder.onnx", "temporal.onnx", "sequence.onnx", "export.json", "config.yaml"]
    )
    assert max(manifest["max_abs_difference_vs_pytorch"].values()) <= 1e-4
    encoder, temporal = split_network(net)
    whole = SequenceModel(net).eval()
    for inputs in (
        {k: v.numpy() for k, v in example_inputs(encoder.out_features, n=3, seed=5).items()},
        real_inputs(tiny_store),
    ):
        t = {k: torch.from_numpy(v) for k, v in inputs.items()}
        with torch.inference_mode():
            embedding = encoder(t["face"], t["pose"])
            sequence = whole(t["faces"], t["poses"])
            b, n = t["faces"].shape[:2]
            per_frame = encoder(t["faces"].flatten(0, 1), t["poses"].flatten(0, 1)).view(b, n, -1)
            decided = temporal(per_frame)
        assert np.abs(run_graph(out / "frame_encoder.onnx", inputs) - embedding.numpy()).max() <= 1e-4
        assert np.abs(run_graph(out / "sequence.onnx", inputs) - sequence.numpy()).max() <= 1e-4
        onnx_per_frame = run_graph(
            out / "frame_encoder.onnx",
            {"face": inputs["faces"].reshape(-1, 50, 50, 3), "pose": inputs["poses"].reshape(-1, 18, 3)},
        ).reshape(b, n, -1)
        assert np.abs(run_graph(out / "temporal.onnx", {"embeddings": onnx_per_frame}) - decided.numpy()).max() <= 1e-4
        assert np.abs(decided.numpy() - sequence.numpy()).max() <= 1e-5  # the two halves are the whole
    names = json.loads((out / "export.json").read_text())["inputs"]
    both = ["faces", "poses"]
    expected = {"intermediate": both, "late": both, "face": ["faces"], "pose": ["poses"], "xae": both, "iae": both}
    assert names["sequence"] == expected[fusion]


@pytest.mark.slow
def test_torchscript_and_int8(tmp_path, tiny_store):
    run, net = make_run(tmp_path / "run", "intermediate")
    inputs = real_inputs(tiny_store, n=8)
    with torch.inference_mode():
        expected = SequenceModel(net).eval()(torch.from_numpy(inputs["faces"]), torch.from_numpy(inputs["poses"]))
    script = export(run, tmp_path / "ts", fmt="torchscript")
    assert script["graphs"]["sequence"] == "sequence.pt"
    assert np.abs(run_graph(tmp_path / "ts" / "sequence.pt", inputs) - expected.numpy()).max() <= 1e-5
    fp32 = export(run, tmp_path / "fp32")
    int8 = export(run, tmp_path / "int8", quantize="int8")
    assert int8["bytes"]["frame_encoder"] < 0.3 * fp32["bytes"]["frame_encoder"]  # int8 linear weights
    quantised = run_graph(tmp_path / "int8" / "sequence.onnx", inputs)
    assert np.abs(quantised - expected.numpy()).max() < 0.05  # close, not equal: that is the trade


@pytest.mark.slow
def test_the_estimator_on_onnx_runtime_answers_as_on_pytorch(tmp_path):
    run, _ = make_run(tmp_path / "run", "late")
    export(run, tmp_path / "export")
    answers = []
    for source, backend in ((run, "torch"), (tmp_path / "export", "onnxruntime")):
        est = StreamingEstimator.from_run(source, backend=backend)
        rng = np.random.default_rng(0)
        est.speech("left", 0.0)
        out = []
        for k in range(25):
            image = rng.integers(0, 255, (96, 128, 3), dtype=np.uint8)
            people = [np.array([[x + i % 3, 15 + 4 * i, 0.9] for i in range(18)], np.float32) for x in (30, 90)]
            out += est.push(image, 80.0 * k, people)
        answers.append(out + est.close())
    torch_out, onnx_out = answers
    assert [e.window_end_ms for e in torch_out] == [e.window_end_ms for e in onnx_out] and len(torch_out) == 3
    for a, b in zip(torch_out, onnx_out, strict=True):
        assert a.prediction == b.prediction and a.probs == pytest.approx(b.probs, abs=1e-4)


def test_bad_input(tmp_path):
    run, _ = make_run(tmp_path / "run", "pose")
    with pytest.raises(AddresseeError, match="expected onnx or torchscript"):
        export(run, tmp_path / "x", fmt="tflite")
    with pytest.raises(AddresseeError, match="use format=onnx"):
        export(run, tmp_path / "x", fmt="torchscript", quantize="int8")
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("x")
    with pytest.raises(AddresseeError, match="is not an earlier export"):
        export(run, tmp_path / "mine")
    with pytest.raises(AddresseeError, match="is not an export folder"):
        StreamingEstimator.from_run(run, backend="onnxruntime")


@pytest.mark.slow
def test_the_export_command_refuses_what_is_not_a_run(tmp_path):
    done = run_python("-m", "addressee.export", f"run={tmp_path / 'nowhere'}", f"out={tmp_path / 'out'}")
    assert done.returncode == 2 and done.stderr.strip().endswith(
        "is not a run folder, a runs:/<run_id> or a models:/<name>/<version>"
    )
    assert not (tmp_path / "out").exists() and not list(tmp_path.glob(".out.tmp-*"))
