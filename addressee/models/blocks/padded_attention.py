"""The ViT's attention on a CPU with fewer passes over memory (docs/models.md#the-vits-attention-on-a-cpu).

XAE's heads are 7 wide (42 / 6), and torch's CPU flash kernel runs them fastest padded with zeros to 16
(`vit.padded_head_dim`). Written with `F.pad` and `F.scaled_dot_product_attention`, that padding costs
more passes over memory than it needs in the training step:

- forward, `F.pad` fills the padded q, k and v with zeros, then copies the values in;
- backward, autograd stacks the three padded gradients into one new tensor (`unbind`'s backward), then
  copies the unpadded part out of it (`F.pad`'s backward): a 3 × [N, heads, T, 16] copy that is not needed.

Here the kernel and its backward (`aten::_scaled_dot_product_flash_attention_for_cpu` and `…_backward`, the
ones `F.scaled_dot_product_attention` calls on a CPU) are called by an autograd function of their own. Its
backward writes each head's unpadded gradient straight into the one [N, T, 3, heads, head_dim] gradient of
the qkv projection's output. The kernels, their inputs and so their results are the same, bit for bit
(tests/test_vit.py): only the copies around them change.

The padded tensors are kept from one step to the next (`Pads`, one set per attention module): their
padding stays zero, so a step only copies the values in, instead of filling ~27 MB a block with zeros
first. A buffer goes back to its module's set when the backward that reads it is done, so one still
saved for a backward to come is never written (a forward without a backward, under `torch.no_grad`,
just makes a new one; a graph kept with `retain_graph` and run again after another forward fails on
autograd's in-place check instead of reading new values).

Used on the CPU, in fp32, outside autocast, while training (the ViT's own `training` flag); evaluation,
export and explanation run `F.scaled_dot_product_attention`.
"""

from __future__ import annotations

import weakref
from typing import Any

import torch
from torch import nn

_FLASH = torch.ops.aten._scaled_dot_product_flash_attention_for_cpu.default
_FLASH_BACKWARD = torch.ops.aten._scaled_dot_product_flash_attention_for_cpu_backward.default


def padded_available(x: torch.Tensor) -> bool:
    """Whether `x` can take this path: an fp32 CPU tensor, no autocast, not traced, scripted or compiled."""
    return (
        x.device.type == "cpu"
        and x.dtype == torch.float32
        and not torch.is_autocast_enabled("cpu")
        and not torch.jit.is_tracing()
        and not torch.jit.is_scripting()
        and not torch.compiler.is_compiling()
    )


class Pads:
    """One attention module's padded buffers that no pending backward reads, by shape: `take` one (or a
    new one of zeros), fill its values, `give` it back once nothing reads it any more."""

    def __init__(self) -> None:
        self.free: dict[tuple, torch.Tensor] = {}

    def take(self, like: torch.Tensor, shape: tuple[int, ...]) -> torch.Tensor:
        buffer = self.free.pop((shape, like.dtype, like.device), None)
        return buffer if buffer is not None else like.new_zeros(shape)

    def give(self, buffer: torch.Tensor) -> None:
        self.free[(tuple(buffer.shape), buffer.dtype, buffer.device)] = buffer


#: Each attention module's `Pads`, held beside it (not in it: nothing of it is saved, copied or pickled).
_PADS: weakref.WeakKeyDictionary[nn.Module, Pads] = weakref.WeakKeyDictionary()


def pads_of(module: nn.Module) -> Pads:
    """`module`'s padded buffers (made on first use, gone with the module)."""
    return _PADS.setdefault(module, Pads())


def _padded(pads: Pads, source: torch.Tensor, parts: int, heads: int, width: int) -> torch.Tensor:
    """[N, T, parts · heads · d] → [N, T, parts, heads, width]: each head's d values, then zeros (a buffer
    of `pads`, whose padding is zero already: only the values are copied in)."""
    n, t, features = source.shape
    d = features // (parts * heads)
    out = pads.take(source, (n, t, parts, heads, width))
    out[..., :d] = source.reshape(n, t, parts, heads, d)
    return out


def _unpadded_into(out: torch.Tensor, part: int, grad: torch.Tensor) -> None:
    """A kernel's gradient [N, heads, T, width] → out[:, :, part] ([N, T, parts, heads, d]), the padding dropped."""
    out[:, :, part] = grad.transpose(1, 2)[..., : out.shape[-1]]


def merged_heads(out: torch.Tensor, d: int) -> torch.Tensor:
    """Per-head outputs [N, heads, T, ≥ d] → [N, T, heads · d], a padding after each head's d dropped."""
    n, h, t, _ = out.shape
    return out[..., :d].transpose(1, 2).reshape(n, t, h * d)


class _SelfAttention(torch.autograd.Function):
    """qkv [N, T, 3E] (the fused projection's output) → the heads' outputs merged [N, T, E]."""

    @staticmethod
    def forward(ctx: Any, qkv: torch.Tensor, pads: Pads, heads: int, width: int, scale: float) -> torch.Tensor:
        padded = _padded(pads, qkv, 3, heads, width)
        q, k, v = padded.permute(2, 0, 3, 1, 4).unbind(0)
        out, logsumexp = _FLASH(q, k, v, 0.0, False, scale=scale)
        ctx.save_for_backward(q, k, v, out, logsumexp)
        ctx.pads, ctx.padded, ctx.heads, ctx.scale = pads, padded, heads, scale
        return merged_heads(out, qkv.shape[-1] // (3 * heads))

    @staticmethod
    def backward(ctx: Any, grad: torch.Tensor) -> tuple[torch.Tensor | None, ...]:
        q, k, v, out, logsumexp = ctx.saved_tensors
        padded_grad = _padded(ctx.pads, grad, 1, ctx.heads, q.shape[-1])
        grad_out = padded_grad[:, :, 0].transpose(1, 2)
        grads = _FLASH_BACKWARD(grad_out, q, k, v, out, logsumexp, 0.0, False, scale=ctx.scale)
        for buffer in (padded_grad, ctx.padded):  # read for the last time
            ctx.pads.give(buffer)
        n, t, e = grad.shape
        grad_qkv = grad.new_empty(n, t, 3, ctx.heads, e // ctx.heads)
        for part, g in enumerate(grads):
            _unpadded_into(grad_qkv, part, g)
        return grad_qkv.view(n, t, 3 * e), None, None, None, None


class _ClassTokenAttention(torch.autograd.Function):
    """The class token's query [N, 1, E] and every token's keys and values [N, T, 2E] → its output [N, 1, E]."""

    @staticmethod
    def forward(
        ctx: Any, q: torch.Tensor, kv: torch.Tensor, pads: Pads, heads: int, width: int, scale: float
    ) -> torch.Tensor:
        padded_q, padded_kv = _padded(pads, q, 1, heads, width), _padded(pads, kv, 2, heads, width)
        query = padded_q[:, :, 0].transpose(1, 2)
        k, v = padded_kv.permute(2, 0, 3, 1, 4).unbind(0)
        out, logsumexp = _FLASH(query, k, v, 0.0, False, scale=scale)
        ctx.save_for_backward(query, k, v, out, logsumexp)
        ctx.pads, ctx.padded, ctx.heads, ctx.scale = pads, (padded_q, padded_kv), heads, scale
        return merged_heads(out, q.shape[-1] // heads)

    @staticmethod
    def backward(ctx: Any, grad: torch.Tensor) -> tuple[torch.Tensor | None, ...]:
        query, k, v, out, logsumexp = ctx.saved_tensors
        padded_grad = _padded(ctx.pads, grad, 1, ctx.heads, query.shape[-1])
        grad_out = padded_grad[:, :, 0].transpose(1, 2)
        grad_q, grad_k, grad_v = _FLASH_BACKWARD(grad_out, query, k, v, out, logsumexp, 0.0, False, scale=ctx.scale)
        for buffer in (padded_grad, *ctx.padded):  # read for the last time
            ctx.pads.give(buffer)
        n, _, e = grad.shape
        d = e // ctx.heads
        q_grad, kv_grad = grad.new_empty(n, 1, 1, ctx.heads, d), grad.new_empty(n, k.shape[2], 2, ctx.heads, d)
        _unpadded_into(q_grad, 0, grad_q)
        _unpadded_into(kv_grad, 0, grad_k)
        _unpadded_into(kv_grad, 1, grad_v)
        return q_grad.view(n, 1, e), kv_grad.view(n, -1, 2 * e), None, None, None, None


def self_attention(qkv: torch.Tensor, pads: Pads, heads: int, width: int, scale: float) -> torch.Tensor:
    """softmax(q kᵀ · scale) v per head, merged: qkv [N, T, 3E] → [N, T, E], heads padded to `width` in
    buffers of `pads`."""
    return _SelfAttention.apply(qkv, pads, heads, width, scale)


def class_token_attention(
    q: torch.Tensor, kv: torch.Tensor, pads: Pads, heads: int, width: int, scale: float
) -> torch.Tensor:
    """The class token's attention: q [N, 1, E], kv [N, T, 2E] → [N, 1, E], heads padded to `width` in
    buffers of `pads`."""
    return _ClassTokenAttention.apply(q, kv, pads, heads, width, scale)
