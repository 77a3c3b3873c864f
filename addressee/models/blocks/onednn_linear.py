"""A linear layer whose forward product and input gradient run on oneDNN, for training on a CPU in fp32.

torch's CPU build sends an fp32 `F.linear` (and the input's gradient in its backward) to MKL's sgemm. For
the ViT's shapes (tens of thousands of token rows, 42 to 168 features) MKL reaches about a third of the
core's peak; oneDNN's matmul, which torch ships for its compiled graphs (`torch.ops.mkldnn._linear_pointwise`),
does the same products two to five times faster here and gives the same numbers, bit for bit: each output
is one dot product over the few input features, summed in the same order (tests/test_onednn_linear.py
checks the layer's outputs and every gradient with `torch.equal`, on the CPU the tests run on; products
of a few rows or a few output features stay MKL's, `SMALLEST`).

The weight's gradient, a sum over every token row, stays MKL's `mm`, as autograd computes it for
`F.linear`: oneDNN sums those rows in another order, and its result differs in the last bits.

Used while training, on the CPU, in fp32, outside autocast (`available`); evaluation, export and
explanation run `F.linear`.
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

_ONEDNN = getattr(torch.ops.mkldnn, "_linear_pointwise", None) if torch.backends.mkldnn.is_available() else None


def available(x: torch.Tensor, weight: torch.Tensor) -> bool:
    """Whether `F.linear(x, weight, …)` can take the oneDNN path: fp32 CPU tensors, no autocast, not traced,
    scripted or compiled, and a torch build with oneDNN's linear."""
    return (
        _ONEDNN is not None
        and x.device.type == "cpu"
        and x.dtype == torch.float32
        and weight.dtype == torch.float32
        and x.dim() >= 2
        and not torch.is_autocast_enabled("cpu")
        and not torch.jit.is_tracing()
        and not torch.jit.is_scripting()
        and not torch.compiler.is_compiling()
    )


#: Where oneDNN's product is taken: at least `SMALLEST` rows and output features, at most `LONGEST_SUM`
#: terms in each dot product. Outside them the two libraries sum differently (a single row: MKL's
#: matrix-vector kernel; a few outputs: another blocking; longer sums: split into blocks at other places)
#: and their results can differ in the last bits, so `F.linear`'s own call is kept there. Measured on the
#: project's AVX-512 CPUs (tests/test_onednn_linear.py holds them to it).
SMALLEST, LONGEST_SUM = 16, 192


def _onednn(rows: torch.Tensor, features: int) -> bool:
    """Whether the product of `rows` [M, K] into `features` outputs goes to oneDNN (`SMALLEST`, `LONGEST_SUM`)."""
    return _ONEDNN is not None and rows.shape[0] >= SMALLEST and features >= SMALLEST and rows.shape[1] <= LONGEST_SUM


class _Linear(torch.autograd.Function):
    """x [..., K], weight [N, K], bias [N] or None → x @ weightᵀ + bias [..., N]; backward as autograd's
    for `F.linear` on a contiguous input (addmm on the rows), the input's gradient on oneDNN."""

    @staticmethod
    def forward(ctx: Any, x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor | None) -> torch.Tensor:
        rows = x.reshape(-1, x.shape[-1]).contiguous()
        ctx.save_for_backward(rows, weight)
        ctx.shape, ctx.has_bias = x.shape, bias is not None
        if _onednn(rows, weight.shape[0]):
            out = _ONEDNN(rows, weight, bias, "none", [], "")  # type: ignore[misc]  # _onednn said it is there
        else:
            out = F.linear(rows, weight, bias)
        return out.view(*x.shape[:-1], weight.shape[0])

    @staticmethod
    def backward(ctx: Any, grad: torch.Tensor) -> tuple[torch.Tensor | None, ...]:
        rows, weight = ctx.saved_tensors
        grad_rows = grad.reshape(-1, grad.shape[-1])
        grad_x = grad_w = grad_b = None
        if ctx.needs_input_grad[0]:
            if _onednn(grad_rows, weight.shape[1]):  # grad @ weight
                grad_x = _ONEDNN(grad_rows.contiguous(), weight.t().contiguous(), None, "none", [], "")  # type: ignore[misc]
            else:
                grad_x = grad_rows.mm(weight)  # addmm's backward for its first factor
            grad_x = grad_x.view(ctx.shape)
        if ctx.needs_input_grad[1]:
            grad_w = grad_rows.t().mm(rows)  # addmm's backward for its second factor, weightᵀ (column-major)
        if ctx.has_bias and ctx.needs_input_grad[2]:
            grad_b = grad_rows.sum(0)
        return grad_x, grad_w, grad_b


def linear(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor | None = None) -> torch.Tensor:
    """`F.linear(x, weight, bias)`, its forward product and input gradient on oneDNN where `available`."""
    if available(x, weight):
        return _Linear.apply(x, weight, bias)
    return F.linear(x, weight, bias)


class Linear(nn.Linear):
    """`nn.Linear` (the same parameters and state dict) that trains through `linear` above; in eval mode,
    or where that path is not available, `F.linear`."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.training:
            return linear(x, self.weight, self.bias)
        return F.linear(x, self.weight, self.bias)
