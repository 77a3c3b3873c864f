"""The linear layer that trains on oneDNN's products (models/blocks/onednn_linear.py): the same outputs and
gradients as `F.linear`, bit for bit, and the ViT trained with it the same to the last bit."""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

from addressee.models.blocks import onednn_linear
from addressee.models.blocks.onednn_linear import Linear, available, linear
from addressee.models.blocks.vit import VisionTransformer


def _forward_backward(fn, x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor | None, grad: torch.Tensor):
    x, weight = x.detach().requires_grad_(), weight.detach().requires_grad_()
    bias = None if bias is None else bias.detach().requires_grad_()
    out = fn(x, weight, bias)
    out.backward(grad)
    return [out.detach(), x.grad, weight.grad, *([] if bias is None else [bias.grad])]


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize(
    ("shape", "features", "with_bias", "strided"),
    [
        ((2320, 42), 168, True, False),  # a ViT's fc1 on token rows
        ((16, 145, 168), 42, True, False),  # fc2 on [N, T, hidden] tokens
        ((16, 145, 42), 126, True, True),  # the class token's slice x[:, :1]-like view: not contiguous
        ((300, 42), 42, False, False),
        ((1, 42), 42, True, False),  # one row, and below: a few output features, a few inputs (MKL's own)
        ((300, 42), 4, True, False),
        ((300, 8), 42, True, False),
        ((300, 192), 64, True, False),  # the longest sum taken; the next, and the 64-wide ViT's fc2, are MKL's
        ((300, 193), 64, True, False),
        ((300, 256), 64, True, False),
    ],
)
def test_the_outputs_and_every_gradient_are_f_linear_s_bit_for_bit(shape, features, with_bias, strided, threads):
    torch.set_num_threads(threads)
    g = torch.Generator().manual_seed(0)
    x = torch.randn(*shape, generator=g)
    if strided:
        x = torch.randn(shape[0], 2 * shape[1], shape[2], generator=g)[:, ::2]
    weight = torch.randn(features, shape[-1], generator=g) * 0.1
    bias = torch.randn(features, generator=g) if with_bias else None
    grad = torch.randn(*x.shape[:-1], features, generator=g)
    assert available(x, weight)
    ours = _forward_backward(onednn_linear._Linear.apply, x, weight, bias, grad)
    theirs = _forward_backward(F.linear, x, weight, bias, grad)
    assert [t.shape for t in ours] == [t.shape for t in theirs]
    assert all(torch.equal(a, b) for a, b in zip(ours, theirs, strict=True))


def test_the_layer_takes_the_path_only_while_training_in_fp32_outside_autocast(monkeypatch):
    calls: list[int] = []
    real = onednn_linear._Linear.apply
    monkeypatch.setattr(onednn_linear._Linear, "apply", lambda *a: calls.append(1) or real(*a))
    layer, x = Linear(8, 4), torch.randn(5, 8)
    layer.train()(x)
    assert calls == [1]
    layer.eval()(x)
    layer.train().double()(x.double())
    with torch.autocast("cpu", torch.bfloat16):
        layer.float()(x)
    assert calls == [1]  # eval, fp64 and autocast took F.linear
    assert torch.equal(linear(x, layer.weight, layer.bias), F.linear(x, layer.weight, layer.bias))


def test_a_vit_trains_the_same_to_the_last_bit_with_and_without_it(monkeypatch):
    """A training step of XAE's ViT (heads 7 → 16, the padded attention): logits, the images' gradient and
    every parameter's gradient equal those with `F.linear` everywhere, and the state dict keeps timm's keys."""
    torch.set_num_threads(1)
    torch.manual_seed(0)
    vit = VisionTransformer(embed_dim=42, num_heads=6, num_classes=5).train()
    assert "blocks.0.attn.qkv.weight" in vit.state_dict() and "blocks.0.mlp.fc2.bias" in vit.state_dict()
    x, grad = torch.randn(4, 3, 50, 50), torch.randn(4, 5)

    def step() -> list[torch.Tensor]:
        vit.zero_grad()
        images = x.clone().requires_grad_()
        logits = vit(images)
        logits.backward(grad)
        return [logits.detach(), images.grad, *(p.grad for p in vit.parameters())]

    calls: list[int] = []
    real = onednn_linear._Linear.apply
    monkeypatch.setattr(onednn_linear._Linear, "apply", lambda *a: calls.append(1) or real(*a))
    fast = step()
    assert len(calls) == 5 * 4 + 5  # qkv, proj, fc1, fc2 of 6 blocks, the last block's qkv as two products
    monkeypatch.setattr(onednn_linear, "available", lambda x, weight: False)
    plain = step()
    assert len(calls) == 25
    assert all(torch.equal(a, b) for a, b in zip(fast, plain, strict=True))
