"""The follow-up face CNN's fused training path (addressee/models/blocks/conv_tanh.py) computes what its
plain layers compute: the same outputs, and gradients no further from float64's than the plain layers'."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from addressee.models.blocks.conv_tanh import dropout_mask, fused_available
from addressee.models.blocks.faces import FaceCNN50


def no_dropout(net: FaceCNN50) -> FaceCNN50:
    for layer in net.features:
        if isinstance(layer, nn.Dropout):
            layer.p = 0.0
    return net


def output_and_grads(net: FaceCNN50, faces: torch.Tensor, fused: bool) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    net.fused_tanh = fused
    net.zero_grad()
    out = net(faces)
    out.square().sum().backward()
    return out.detach().double(), {name: p.grad.detach().double().clone() for name, p in net.named_parameters()}


def grad_fns(out: torch.Tensor) -> set[str]:
    """The names of every autograd node behind `out`."""
    seen, todo, names = set(), [out.grad_fn], set()
    while todo:
        fn = todo.pop()
        if fn is None or fn in seen:
            continue
        seen.add(fn)
        names.add(type(fn).__name__)
        todo.extend(next_fn for next_fn, _ in fn.next_functions)
    return names


@pytest.fixture(scope="module")
def faces() -> torch.Tensor:
    return torch.randn(12, 3, 50, 50, generator=torch.Generator().manual_seed(0))


def test_the_fused_path_gives_the_plain_layers_outputs_and_gradients(faces):
    torch.manual_seed(0)
    net = no_dropout(FaceCNN50()).train()
    exact_out, exact = output_and_grads(net.double(), faces.double(), fused=False)
    net.float()
    plain_out, plain = output_and_grads(net, faces, fused=False)
    fused_out, fused = output_and_grads(net, faces, fused=True)
    torch.testing.assert_close(fused_out, plain_out, rtol=0, atol=1e-6)
    for name, g in exact.items():
        scale = g.abs().max().item()
        plain_error = (plain[name] - g).abs().max().item()
        fused_error = (fused[name] - g).abs().max().item()
        assert fused_error <= 2 * plain_error + 1e-6 * scale, name


def test_training_on_the_cpu_takes_the_fused_path_and_evaluation_the_plain_one(faces):
    net = FaceCNN50().train()
    assert "_ConvTanhBackward" in grad_fns(net(faces))
    assert "_ConvTanhBackward" not in grad_fns(FaceCNN50(activation_name="relu").train()(faces))
    with torch.autocast("cpu", dtype=torch.bfloat16):
        assert not fused_available(faces)
        assert "_ConvTanhBackward" not in grad_fns(net(faces))
    net.eval()
    assert "_ConvTanhBackward" not in grad_fns(net(faces))
    assert not fused_available(faces.double())


def test_dropout_mask_keeps_one_minus_p_and_scales_what_it_keeps():
    torch.manual_seed(0)
    x = torch.rand(200_000) + 1.0
    x.requires_grad_(True)
    out = dropout_mask(x, 0.2)
    kept = out != 0
    share = kept.float().mean().item()
    assert abs(share - 0.8) < 4 * (0.8 * 0.2 / x.numel()) ** 0.5  # four binomial standard deviations
    torch.testing.assert_close(out[kept], x.detach()[kept] / 0.8)
    out.sum().backward()
    torch.testing.assert_close(x.grad, kept.float() / 0.8)
    assert dropout_mask(x, 0.0) is x
    assert not dropout_mask(x, 1.0).any()


def test_the_fused_path_draws_the_same_masks_from_the_same_seed(faces):
    net = FaceCNN50().train()
    torch.manual_seed(3)
    first = net(faces)
    torch.manual_seed(3)
    assert torch.equal(net(faces), first)


def test_dropout_mask_is_the_uniforms_formula_bit_for_bit_and_hands_back_a_channels_last_gradient():
    """dropout_mask's one-mask autograd function gives x · (u ≥ p) · 1/(1 − p) and its gradient exactly,
    from the same uniforms; on a channels-last input its gradient is channels-last whatever comes back."""
    x = torch.randn(4, 16, 6, 6).contiguous(memory_format=torch.channels_last).requires_grad_(True)
    plain = x.detach().clone().requires_grad_(True)
    grad = torch.randn(4, 16, 6, 6)  # contiguous, as a flatten's backward gives it
    torch.manual_seed(5)
    out = dropout_mask(x, 0.3)
    torch.manual_seed(5)
    want = plain * (torch.rand_like(plain) >= 0.3) * (1.0 / (1.0 - 0.3))
    assert torch.equal(out, want)
    out.backward(grad)
    want.backward(grad)
    assert torch.equal(x.grad, plain.grad)
    assert x.grad.is_contiguous(memory_format=torch.channels_last)
