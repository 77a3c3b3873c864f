"""The composed models (IAE, XAE and XAE's six ablations) against the XAE code's own modules.

tests/data/xae_reference_golden.json holds, per model, the log-probabilities that the reference code's
modules computed from this project's weights for torch.manual_seed(0) (exported with `to_theirs`, their
recurrent attention started from a zero state), the parameter counts of those modules and the tensor names
and shapes of their state dicts; its `produced_by` names the reference commit and the timm version. Neither
timm nor the reference code is needed here. The checkpoint import (`python -m addressee.models import-xae`)
is checked for a lossless round trip and for its refusals of an incomplete or ill-shaped folder.
"""

from __future__ import annotations

import functools
import json
import subprocess
from pathlib import Path
from typing import Any

import pytest
import torch
from launcher import run_python
from torch import nn

from addressee.models.loading import load_network, network_for
from addressee.models.split import SequenceModel
from addressee.models.xae_checkpoints import FILES, export_checkpoints, model_config, to_ours, to_theirs
from addressee.paths import PROJECT_DIR

GOLDEN_PATH = Path(__file__).parent / "data" / "xae_reference_golden.json"
GOLDEN: dict[str, Any] = json.loads(GOLDEN_PATH.read_text())
VARIANTS: list[str] = list(GOLDEN["variants"])
#: The golden's log-probabilities are rounded to 7 significant digits.
TOLERANCE = 1e-5


def n_parameters(*modules: nn.Module) -> int:
    """The number of parameters of `modules` together."""
    return sum(p.numel() for module in modules for p in module.parameters())


def golden_inputs() -> tuple[torch.Tensor, torch.Tensor]:
    """The golden's inputs: uint8 faces [2, 10, 50, 50, 3] and poses [2, 10, 18, 3] in [-1, 1)."""
    g = torch.Generator().manual_seed(2)
    faces = torch.randint(0, 256, (2, 10, 50, 50, 3), dtype=torch.uint8, generator=g)
    poses = torch.rand((2, 10, 18, 3), generator=g) * 2 - 1
    return faces, poses


@functools.cache
def seeded_network(variant: str) -> nn.Module:
    """Model preset `variant`, initialised after torch.manual_seed(0), in evaluation mode (built once; the
    tests only read it)."""
    torch.manual_seed(0)
    return network_for(model_config(variant)).eval()


def import_xae(folder: Path, out: Path, variant: str) -> subprocess.CompletedProcess[str]:
    """`python -m addressee.models import-xae FOLDER OUT variant=VARIANT` with this interpreter."""
    return run_python("-m", "addressee.models", "import-xae", str(folder), str(out), f"variant={variant}",
                      cwd=PROJECT_DIR, timeout=120)  # fmt: skip


def test_the_golden_covers_xae_and_iae() -> None:
    """The fixture holds the two headline models and says what produced it."""
    assert {"xae", "iae"} <= set(VARIANTS)
    assert {"reference_commit", "timm"} <= set(GOLDEN["produced_by"])


@pytest.mark.parametrize("variant", VARIANTS)
def test_log_probabilities_match_the_reference_modules(variant: str) -> None:
    """Our store-format path (input transform + network) gives the reference modules' log-probabilities."""
    torch.set_num_threads(1)
    net = seeded_network(variant)
    faces, poses = golden_inputs()
    with torch.no_grad():
        log_probs = SequenceModel(net)(faces, poses)
    expected = torch.tensor(GOLDEN["variants"][variant]["log_probs"])
    assert log_probs.shape == expected.shape
    assert (log_probs - expected).abs().max().item() <= TOLERANCE


@pytest.mark.parametrize("variant", VARIANTS)
def test_parameter_counts_match_the_reference_modules(variant: str) -> None:
    """Each part has as many parameters as the reference sub-network saved in its place, and so does the whole."""
    net = seeded_network(variant)
    theirs = GOLDEN["variants"][variant]["parameters"]
    ours = {
        "face_net": n_parameters(net.face_encoder),
        "pose_net": n_parameters(net.pose_encoder),
        "self_attention_net": n_parameters(net.fusion.merge),
        "post_fusion_net": n_parameters(net.fusion.temporal, net.head),
        "total": n_parameters(net),
    }
    assert ours == {**theirs, "self_attention_net": theirs.get("self_attention_net", 0)}
    assert ours["total"] == sum(count for name, count in ours.items() if name != "total")


@pytest.mark.parametrize("variant", VARIANTS)
def test_export_writes_the_reference_modules_state_dicts(variant: str) -> None:
    """`to_theirs` gives, file by file, the tensor names and shapes of the reference modules' own state dicts."""
    exported = to_theirs(seeded_network(variant))
    shapes = {file: {name: list(t.shape) for name, t in state.items()} for file, state in exported.items()}
    assert shapes == GOLDEN["variants"][variant]["state_dict_shapes"]


def assert_same_weights(imported: nn.Module, original: nn.Module) -> None:
    """The same tensor names, in the same order, with equal values."""
    got, want = imported.state_dict(), original.state_dict()
    assert list(got) == list(want)
    for name, tensor in want.items():
        assert torch.equal(got[name], tensor), name


@pytest.mark.slow  # launches python -m addressee.models
def test_export_then_import_through_the_cli_keeps_every_tensor(tmp_path: Path) -> None:
    """XAE's weights written in the reference layout and read back by the CLI are the same tensors."""
    net = seeded_network("xae")
    export_checkpoints(net, tmp_path / "theirs")
    done = import_xae(tmp_path / "theirs", tmp_path / "run", "xae")
    assert done.returncode == 0, done.stderr
    assert_same_weights(load_network(tmp_path / "run"), net)


@pytest.mark.parametrize("variant", VARIANTS)
def test_export_then_import_keeps_every_tensor(variant: str, tmp_path: Path) -> None:
    """Every model's weights survive the round trip through the reference layout's files, one file per
    reference sub-network (the face-versus-pose attention's only where the model has it)."""
    net = seeded_network(variant)
    written = export_checkpoints(net, tmp_path)
    expected = {file for key, file in FILES.items() if key != "fusion.merge"}
    if "self_attention_net" in GOLDEN["variants"][variant]["parameters"]:
        expected.add(FILES["fusion.merge"])
    assert {path.name for path in written} == expected
    state, original = to_ours(tmp_path, net), net.state_dict()
    assert sorted(state) == sorted(original)  # file by file, so not in the network's order
    for name, tensor in original.items():
        assert torch.equal(state[name], tensor), name


def exported_xae(folder: Path) -> Path:
    """The seeded XAE model's weights in the reference layout, in `folder`."""
    export_checkpoints(seeded_network("xae"), folder)
    return folder


def assert_refused(done: subprocess.CompletedProcess[str], file: Path, out: Path) -> None:
    """A non-zero exit, one `error: <file>: …` line on stderr, and no run folder written."""
    assert done.returncode != 0
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith(f"error: {file}: "), lines[0]
    assert not out.exists()


@pytest.mark.slow  # launches python -m addressee.models
def test_a_folder_without_the_post_fusion_file_is_refused(tmp_path: Path) -> None:
    """A checkpoint folder that lacks post_fusion_net_model.pth is refused, naming that file."""
    folder = exported_xae(tmp_path / "theirs")
    missing = folder / FILES["post_fusion"]
    missing.unlink()
    assert_refused(import_xae(folder, tmp_path / "run", "xae"), missing, tmp_path / "run")


@pytest.mark.slow  # launches python -m addressee.models
def test_a_wrongly_shaped_tensor_is_refused(tmp_path: Path) -> None:
    """A tensor whose shape does not fit the model is refused, naming its file."""
    folder = exported_xae(tmp_path / "theirs")
    path = folder / FILES["post_fusion"]
    state = torch.load(path, weights_only=True)
    state["MLP.weight"] = torch.zeros(4, state["MLP.weight"].shape[1])  # four classes instead of three
    torch.save(state, path)
    done = import_xae(folder, tmp_path / "run", "xae")
    assert_refused(done, path, tmp_path / "run")
    assert "MLP.weight" in done.stderr
