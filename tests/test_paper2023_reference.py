"""The 2023 networks (four fusions × two heads) against the 2023 reference implementation's own modules.

tests/data/paper2023_reference_golden.json holds, per network, the log-probabilities that the reference's
modules (its face and pose CNNs, its LSTM modules and its late-fusion classifier, composed as its training
loop composes them: face ⊕ 29 × pose per frame for the intermediate fusion) computed from this project's
weights after torch.manual_seed(0), and the parameter count of those modules; its `produced_by` names the
reference commit and the inputs. The reference code is not needed here."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from addressee.models import build_model, count_parameters

GOLDEN = json.loads((Path(__file__).parent / "data" / "paper2023_reference_golden.json").read_text())
#: The golden's log-probabilities are rounded to 7 significant digits.
TOLERANCE = 1e-5


def golden_inputs() -> tuple[torch.Tensor, torch.Tensor]:
    """The golden's network inputs: faces [2, 10, 3, 160, 160] and poses [2, 10, 1, 18, 3], standard normal."""
    g = torch.Generator().manual_seed(3)
    return torch.randn(2, 10, 3, 160, 160, generator=g), torch.randn(2, 10, 1, 18, 3, generator=g)


def test_the_golden_covers_every_2023_network():
    assert set(GOLDEN["networks"]) == {f"{f}/{h}" for f in ("intermediate", "late", "face", "pose")
                                       for h in ("three_class", "binary")}  # fmt: skip
    assert "B_TRAIN/models.py" in GOLDEN["produced_by"]["reference"]


@pytest.mark.slow  # eight networks of up to 91.7 M parameters, built and run at 160×160
@pytest.mark.parametrize("network", sorted(GOLDEN["networks"]))
def test_log_probabilities_and_parameters_match_the_reference_modules(network):
    fusion, head = network.split("/")
    golden = GOLDEN["networks"][network]
    torch.manual_seed(0)
    net = build_model(fusion, head).eval()
    assert count_parameters(net) == golden["parameters"]
    faces, poses = golden_inputs()
    with torch.no_grad():
        log_probs = net(
            faces if net.face_encoder is not None else None, poses if net.pose_encoder is not None else None
        )
    torch.testing.assert_close(log_probs, torch.tensor(golden["log_probs"]), atol=TOLERANCE, rtol=0)
