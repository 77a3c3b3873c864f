"""A linear layer whose bf16 training step computes its weight gradient straight into fp32.

Under bf16 autocast a plain `nn.Linear` computes its weight gradient as a bf16 matrix product and then
casts it to the fp32 of the master weight: for the face encoder's 18,496 → 4,624 layer that is a
171 MB bf16 tensor written, read again and written as 342 MB of fp32 every step, and a rounding to bf16
on the way. `MixedLinear` asks oneDNN for the product of the same bf16 operands with fp32 output
(`torch.backends.mkldnn.matmul.fp32_precision = "bf16"` around that one product): the same products, summed
in fp32 as before, without the bf16 rounding of the result or the cast. The forward pass and the input's
gradient are autocast's own (bf16 operands, bf16 result). Outside bf16 autocast training on the CPU — fp32
training, evaluation, export, explanation — it is `nn.Linear`; its parameters and state dict are always
`nn.Linear`'s. docs/training.md#the-cpu-fast-path has the figures.
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F
from torch import nn


class MixedLinear(nn.Linear):
    """`nn.Linear`, with an fp32 weight gradient taken from bf16 operands in bf16-autocast CPU training."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.training and torch.is_grad_enabled() and self._bf16_autocast(x):
            return _BF16Linear.apply(x, self.weight, self.bias)
        return super().forward(x)

    def _bf16_autocast(self, x: torch.Tensor) -> bool:
        return (
            x.device.type == "cpu"
            and torch.is_autocast_enabled("cpu")
            and torch.get_autocast_dtype("cpu") == torch.bfloat16
            and self.weight.dtype == torch.float32
        )


class _BF16Linear(torch.autograd.Function):
    @staticmethod
    def forward(ctx: Any, x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor | None) -> torch.Tensor:
        bf16 = torch.bfloat16
        x16, w16 = x.to(bf16), weight.to(bf16)  # what autocast casts for F.linear
        ctx.save_for_backward(x16, w16)
        ctx.x_dtype, ctx.has_bias = x.dtype, bias is not None
        with torch.autocast("cpu", enabled=False):
            return F.linear(x16, w16, bias.to(bf16) if bias is not None else None)

    @staticmethod
    def backward(ctx: Any, grad: torch.Tensor) -> tuple[torch.Tensor | None, ...]:
        x16, w16 = ctx.saved_tensors
        grad16 = grad.to(torch.bfloat16)
        flat_x, flat_grad = x16.reshape(-1, x16.shape[-1]), grad16.reshape(-1, grad16.shape[-1])
        grad_x = grad_w = grad_b = None
        with torch.autocast("cpu", enabled=False):
            if ctx.needs_input_grad[0]:
                grad_x = (grad16 @ w16).to(ctx.x_dtype)
            if ctx.needs_input_grad[1]:
                grad_w = _fp32_product(flat_grad.t(), flat_x)
            if ctx.has_bias and ctx.needs_input_grad[2]:
                grad_b = flat_grad.float().sum(0)
        return grad_x, grad_w, grad_b


def _fp32_product(a16: torch.Tensor, b16: torch.Tensor) -> torch.Tensor:
    """a16 @ b16 (both bf16) with fp32 accumulation and an fp32 result: oneDNN's bf16 arithmetic for an
    fp32 product, whose operands (upcast bf16) it reads back exactly."""
    flags = torch.backends.mkldnn.matmul  # type: ignore[attr-defined]  # torch 2.13 has it; its stubs lack it
    before = flags.fp32_precision
    flags.fp32_precision = "bf16"
    try:
        return a16.float() @ b16.float()
    finally:
        flags.fp32_precision = before
