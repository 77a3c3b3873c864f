from __future__ import annotations

import pytest
import torch

from addressee.models import FUSIONS, HEADS, build_model, count_parameters
from addressee.models.mixed import MixedLinear

# method §6, trainable parameters: (3-class, binary)
EXPECTED = {
    "intermediate": (91_706_749, 91_706_620),
    "late": (90_869_373, 90_869_244),
    "face": (90_512_097, 90_511_968),
    "pose": (324_767, 324_638),
}


@pytest.mark.parametrize("fusion", list(FUSIONS))
@pytest.mark.parametrize("head", list(HEADS))
def test_parameter_counts(fusion, head):
    net = build_model(fusion, head)
    assert count_parameters(net) == EXPECTED[fusion][0 if head == "three_class" else 1]


def test_encoder_counts():
    net = build_model("intermediate", "three_class")
    assert count_parameters(net.face_encoder) == 88_209_630
    assert count_parameters(net.pose_encoder) == 6_812


@pytest.fixture(scope="module")
def batch():
    g = torch.Generator().manual_seed(0)
    return torch.randn(2, 10, 3, 160, 160, generator=g), torch.randn(2, 10, 1, 18, 3, generator=g)


@pytest.mark.parametrize("fusion", list(FUSIONS))
@pytest.mark.parametrize("head", list(HEADS))
def test_forward_shapes_and_none_modality(fusion, head, batch):
    torch.manual_seed(0)
    net = build_model(fusion, head).eval()
    faces, poses = batch
    with torch.no_grad():
        out = net(faces, poses)
        assert out.shape == (2, HEADS[head])
        torch.testing.assert_close(out.exp().sum(dim=1), torch.ones(2))  # log-probabilities
        if fusion == "pose":
            torch.testing.assert_close(net(None, poses), out)
        if fusion == "face":
            torch.testing.assert_close(net(faces, None), out)


def test_overrides_reach_the_fusion():
    net = build_model("intermediate", "three_class", pose_repeat=1, hidden=64)
    assert net.fusion.temporal.lstm.input_size == 578 + 20 and net.fusion.temporal.lstm.hidden_size == 64
    small = build_model("face", "binary", image_size=80)  # the flatten size follows the input size
    assert small(torch.randn(1, 10, 3, 80, 80), None).shape == (1, 2)


def test_unknown_fusion():
    with pytest.raises(ValueError, match="unknown fusion 'attention'"):
        build_model("attention", "three_class")


def test_channels_last_face_encoder_computes_the_same():
    """The fast path's memory format changes the layout, not the numbers or the state dict."""
    torch.manual_seed(0)
    plain = build_model("face", "three_class", image_size=64).eval()
    fast = build_model("face", "three_class", image_size=64).eval()
    fast.load_state_dict(plain.state_dict())
    fast.face_encoder.use_channels_last()
    assert fast.face_encoder.features[0].weight.is_contiguous(memory_format=torch.channels_last)
    faces = torch.randn(2, 10, 3, 64, 64)
    with torch.inference_mode():
        assert torch.allclose(plain(faces, None), fast(faces, None), atol=1e-5)
    assert all(torch.equal(v, plain.state_dict()[k]) for k, v in fast.state_dict().items())


def _linear_step(layer: torch.nn.Linear, x: torch.Tensor, grad: torch.Tensor, autocast: bool):
    layer.zero_grad(set_to_none=True)
    x = x.clone().requires_grad_()
    with torch.autocast("cpu", dtype=torch.bfloat16, enabled=autocast):
        y = layer(x)
    y.backward(grad.to(y.dtype))
    return y.detach(), x.grad, layer.weight.grad, layer.bias.grad


@pytest.mark.parametrize("autocast", [True, False])
def test_mixed_linear_is_autocasts_linear_with_an_unrounded_weight_gradient(autocast):
    """Under bf16 autocast: the output and the input's gradient are nn.Linear's bit for bit; the weight
    gradient is the same bf16 products summed in fp32, not rounded to bf16, so it is closer to the exact
    product. Without autocast it is nn.Linear."""
    torch.manual_seed(0)
    plain = torch.nn.Linear(300, 70).train()
    mixed = MixedLinear(300, 70).train()
    mixed.load_state_dict(plain.state_dict())
    x, grad = torch.randn(4, 25, 300).bfloat16().float(), torch.randn(4, 25, 70)
    y0, gx0, gw0, gb0 = _linear_step(plain, x, grad, autocast)
    y1, gx1, gw1, gb1 = _linear_step(mixed, x, grad, autocast)
    assert y1.dtype == y0.dtype and torch.equal(y0, y1) and torch.equal(gx0, gx1)
    assert gw1.dtype == torch.float32 and gb1.dtype == torch.float32
    if not autocast:
        assert torch.equal(gw0, gw1) and torch.equal(gb0, gb1)
        return
    g16 = grad.bfloat16().double().reshape(-1, 70)
    exact_w = g16.t() @ x.double().reshape(-1, 300)  # the bf16 operands' product in fp64
    assert (gw1.double() - exact_w).abs().max() < 1e-3 * exact_w.abs().max()
    assert (gw1.double() - exact_w).abs().mean() < (gw0.double() - exact_w).abs().mean() / 10
    torch.testing.assert_close(gw1, gw0, rtol=1e-2, atol=2e-2)
    torch.testing.assert_close(gb1, g16.sum(0).float(), rtol=1e-5, atol=1e-5)
    assert torch.backends.mkldnn.matmul.fp32_precision == "none"  # the one product's setting is undone


def test_the_face_encoder_trains_its_large_layer_with_mixed_linear():
    net = build_model("intermediate", "three_class", image_size=64)
    first = net.face_encoder.project[0]
    assert isinstance(first, MixedLinear) and isinstance(first, torch.nn.Linear)
    assert set(first.state_dict()) == {"weight", "bias"}
