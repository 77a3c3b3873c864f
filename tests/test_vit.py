"""The plain-PyTorch ViT is timm's VisionTransformer parameter for parameter: its parameter counts, its
state-dict layout, its explicit-attention pass, and its output against a golden that timm computed from
this ViT's weights (tests/data/vit_golden.json; its note names the timm version)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from addressee.models.blocks.vit import VisionTransformer

GOLDEN = Path(__file__).parent / "data" / "vit_golden.json"

#: (embed_dim, num_classes) → the parameter count of timm's VisionTransformer(img_size=50, patch_size=4,
#: depth=6, num_heads=6) with them, as measured on timm 1.0.31.
TIMM_PARAMETERS = {(42, 185): 146_513, (30, 75): 75_375, (66, 13): 332_653, (180, 16): 2_385_196}


def n_parameters(module: torch.nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())


@pytest.mark.parametrize(("embed_dim", "num_classes"), list(TIMM_PARAMETERS))
def test_parameter_counts_are_timms(embed_dim: int, num_classes: int):
    vit = VisionTransformer(num_classes=num_classes, embed_dim=embed_dim)
    assert n_parameters(vit) == TIMM_PARAMETERS[embed_dim, num_classes]
    assert (vit.out_features, vit.image_size, vit.n_patches, vit.grid) == (num_classes, 50, 144, 12)


def test_state_dict_layout_is_timms():
    e, c, depth = 42, 185, 6
    shapes = {k: tuple(v.shape) for k, v in VisionTransformer(num_classes=c, embed_dim=e).state_dict().items()}
    expected = {
        "cls_token": (1, 1, e),
        "pos_embed": (1, 145, e),
        "patch_embed.proj.weight": (e, 3, 4, 4),
        "patch_embed.proj.bias": (e,),
    }
    for i in range(depth):
        for name, (out, inp) in {
            "norm1": (e, None),
            "attn.qkv": (3 * e, e),
            "attn.proj": (e, e),
            "norm2": (e, None),
            "mlp.fc1": (4 * e, e),
            "mlp.fc2": (e, 4 * e),
        }.items():
            expected[f"blocks.{i}.{name}.weight"] = (out,) if inp is None else (out, inp)
            expected[f"blocks.{i}.{name}.bias"] = (out,)
    expected |= {"norm.weight": (e,), "norm.bias": (e,), "head.weight": (c, e), "head.bias": (c,)}
    assert list(shapes) == list(expected)  # the order too: timm's
    assert shapes == expected


def test_initialisation_follows_timms_scheme():
    torch.manual_seed(0)
    vit = VisionTransformer(num_classes=16, embed_dim=180)
    assert vit.cls_token.abs().max() < 1e-5
    assert 0.015 < vit.pos_embed.std() < 0.025
    for name, module in vit.named_modules():
        if isinstance(module, torch.nn.Linear):
            assert torch.all(module.bias == 0), name
            assert 0.015 < module.weight.std() < 0.025, name
        if isinstance(module, torch.nn.LayerNorm):
            assert module.eps == 1e-6 and torch.all(module.weight == 1) and torch.all(module.bias == 0), name


def test_forward_with_attention_agrees_with_forward():
    torch.set_num_threads(1)
    torch.manual_seed(0)
    vit = VisionTransformer().eval()
    x = torch.randn(3, 3, 50, 50)
    with torch.no_grad():
        logits = vit(x)
        logits_explicit, attention = vit.forward_with_attention(x)
    assert logits.shape == (3, 185)
    assert (logits - logits_explicit).abs().max() <= 1e-6
    assert attention.shape == (3, 6, 6, 144)  # [N, depth, heads, n_patches]
    assert attention.min() >= 0 and attention.max() <= 1
    sums = attention.sum(-1)
    assert sums.max() <= 1 + 1e-6
    assert sums.min() < 1 - 1e-4  # the cls → cls entry is dropped, not renormalised away


def test_output_matches_timms_golden():
    torch.set_num_threads(1)
    golden = json.loads(GOLDEN.read_text())
    torch.manual_seed(0)
    vit = VisionTransformer(num_classes=185, embed_dim=42).eval()
    torch.manual_seed(1)
    x = torch.randn(2, 3, 50, 50)
    with torch.no_grad():
        out = vit(x).numpy()
    want = np.asarray(golden["output"], dtype=np.float64)
    assert out.shape == want.shape == (2, 185)
    assert np.abs(out - want).max() <= 1e-5, golden["note"]


def test_wrong_image_size_is_refused():
    with pytest.raises(ValueError, match="50×50"):
        VisionTransformer()(torch.zeros(1, 3, 48, 48))


def test_onnx_export_runs_in_onnxruntime(tmp_path: Path):
    torch.set_num_threads(1)
    import onnxruntime as ort

    torch.manual_seed(0)
    vit = VisionTransformer().eval()
    path = tmp_path / "vit.onnx"
    torch.onnx.export(
        vit,
        (torch.randn(2, 3, 50, 50),),
        str(path),
        opset_version=17,
        dynamo=False,
        input_names=["images"],
        output_names=["logits"],
        dynamic_axes={"images": {0: "n"}, "logits": {0: "n"}},
    )
    x = torch.randn(3, 3, 50, 50)
    (got,) = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"]).run(None, {"images": x.numpy()})
    with torch.no_grad():
        assert np.abs(got - vit(x).numpy()).max() <= 1e-5


@pytest.mark.parametrize(("embed_dim", "num_heads"), [(42, 6), (64, 4)])  # heads padded 7 → 16; 16, none
def test_the_training_attention_equals_the_plain_one_bit_for_bit(embed_dim: int, num_heads: int, monkeypatch):
    """While training on the CPU in fp32 the attention calls the flash kernel and its backward itself
    (padded_attention.py): the logits and every gradient are those of F.scaled_dot_product_attention's
    path, exactly; in eval mode that path is taken."""
    import addressee.models.blocks.vit as vit_module

    torch.set_num_threads(1)
    torch.manual_seed(0)
    vit = VisionTransformer(embed_dim=embed_dim, num_heads=num_heads, num_classes=5)
    x, grad = torch.randn(3, 3, 50, 50), torch.randn(3, 5)
    calls: list[str] = []
    for name in ("self_attention", "class_token_attention"):
        real = getattr(vit_module, name)
        monkeypatch.setattr(vit_module, name, lambda *a, _real=real, _name=name: calls.append(_name) or _real(*a))

    def step(train: bool) -> list[torch.Tensor]:
        vit.train(train).zero_grad()
        images = x.clone().requires_grad_()
        logits = vit(images)
        logits.backward(grad)
        return [logits.detach(), images.grad, *(p.grad for p in vit.parameters())]

    fast = step(True)
    assert calls == ["self_attention"] * 5 + ["class_token_attention"]  # depth 6: the last block's class token
    evaluated = step(False)
    assert len(calls) == 6  # eval mode: F.scaled_dot_product_attention
    monkeypatch.setattr(vit_module, "padded_available", lambda x: False)
    plain = step(True)
    assert len(calls) == 6
    assert all(torch.equal(a, b) for a, b in zip(fast, plain, strict=True))
    assert all(torch.equal(a, b) for a, b in zip(fast, evaluated, strict=True))  # no dropout: the same function


def test_the_padded_buffers_are_reused_and_never_written_while_a_backward_needs_them():
    """The training attention keeps its zero-padded q/k/v from step to step (padded_attention.Pads): a
    second step reuses them and gives the first step's answer; two forwards before either backward
    (two graphs alive) each get buffers of their own, so both backwards are still exact."""
    from addressee.models.blocks import padded_attention

    torch.set_num_threads(1)
    torch.manual_seed(0)
    vit = VisionTransformer(num_classes=5).train()
    x, grad = torch.randn(2, 3, 50, 50), torch.randn(2, 5)
    pads = padded_attention.pads_of(vit.blocks[0].attn)

    def gradients(*logits: torch.Tensor) -> list[torch.Tensor]:
        vit.zero_grad()
        for out in logits:
            out.backward(grad)
        return [p.grad.clone() for p in vit.parameters()]

    first = gradients(vit(x))
    kept = {key: buffer.data_ptr() for key, buffer in pads.free.items()}
    assert len(kept) == 2  # the block's padded q, k, v and its padded gradient, given back after the backward
    second = gradients(vit(x))
    assert {key: buffer.data_ptr() for key, buffer in pads.free.items()} == kept  # the same memory again
    assert all(torch.equal(a, b) for a, b in zip(first, second, strict=True))
    both = gradients(vit(x), vit(x))  # the second forward must not overwrite the first one's saved tensors
    assert all(torch.allclose(2 * a, b, rtol=1e-5, atol=1e-7) for a, b in zip(first, both, strict=True))
