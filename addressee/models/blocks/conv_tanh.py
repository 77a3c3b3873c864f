"""The follow-up face CNN's training step on a CPU, with fewer passes over memory
(docs/models.md#the-face-cnns-training-step).

`FaceCNN50` is four 5×5 convolutions on small images, each followed by tanh, and two 2×2 max-pools with
dropout. On a CPU its training step is dominated by memory traffic rather than arithmetic. Three things
in that step are slower than they need to be:

- torch's CPU `tanh` is a separate pass, and an unusually slow one: about 6× the time of `sigmoid` on the
  same tensor. oneDNN can apply tanh to the convolution's output while it is still in cache (the post-op
  that torch.compile's CPU backend uses for inference). `conv_tanh` does that in the forward pass. Its
  backward needs only tanh's output, y: dL/dz = dL/dy · (1 − y²), then the convolution's own backward.
- the max-pools run much faster on channels-last tensors (NHWC): about 6× on these shapes. So do most
  of the convolutions' backward passes.
- `nn.Dropout` draws its mask with `bernoulli_`, about 3× slower than `rand_like` on the CPU.
  `dropout_mask` draws uniforms and keeps those ≥ p. The keep probability and the 1/(1 − p) scaling are
  the same, but the random stream is not: a seed gives other masks than `nn.Dropout` would. Its mask is
  one float tensor made in place from the uniforms, and its backward hands the max-pool before it a
  channels-last gradient.

These are used only on the CPU, in fp32, outside autocast, while training. Evaluation, export and
explanation run the plain `nn.Sequential`. The two paths agree within float32 rounding
(tests/test_conv_tanh.py).
"""

from __future__ import annotations

from typing import Any

import torch

_PADDING, _STRIDE, _DILATION = [0, 0], [1, 1], [1, 1]


def fused_available(x: torch.Tensor) -> bool:
    """Whether `x` can take the fused path: an fp32 CPU tensor, oneDNN present, no autocast."""
    return (
        x.device.type == "cpu"
        and x.dtype == torch.float32
        and torch.backends.mkldnn.is_available()
        and not torch.is_autocast_enabled("cpu")
    )


class _ConvTanh(torch.autograd.Function):
    """tanh(conv2d(x, w, b)), valid padding, stride 1: oneDNN's convolution with a tanh post-op forward;
    tanh's backward from its output, then aten's convolution backward."""

    @staticmethod
    def forward(ctx: Any, x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
        y = torch.ops.mkldnn._convolution_pointwise(x, weight, bias, _PADDING, _STRIDE, _DILATION, 1, "tanh", [], "")
        ctx.save_for_backward(x, weight, y)
        return y

    @staticmethod
    def backward(ctx: Any, grad: torch.Tensor) -> tuple[torch.Tensor | None, ...]:
        x, weight, y = ctx.saved_tensors
        grad_z = torch.ops.aten.tanh_backward(grad.contiguous(memory_format=torch.channels_last), y)
        grad_x, grad_w, grad_b = torch.ops.aten.convolution_backward(
            grad_z, x, weight, [weight.shape[0]], _STRIDE, _PADDING, _DILATION, False, [0, 0], 1,
            list(ctx.needs_input_grad),
        )  # fmt: skip
        return grad_x, grad_w, grad_b


def conv_tanh(x: torch.Tensor, conv: torch.nn.Conv2d) -> torch.Tensor:
    """tanh(conv(x)) for a channels-last fp32 CPU `x` and a valid-padding, stride-1 `conv` with a bias."""
    return _ConvTanh.apply(x, conv.weight, conv.bias)


class _Dropout(torch.autograd.Function):
    """x · m, m = 1/(1 − p) where a uniform drawn for the element is ≥ p, else 0: one float mask, made in
    place from the uniforms, multiplied forward and backward. The backward's gradient is made channels-last
    when x is (the max-pool before it runs ≈ 5× faster backward on a channels-last gradient; the one
    coming back through the flatten after the last dropout is not)."""

    @staticmethod
    def forward(ctx: Any, x: torch.Tensor, p: float) -> torch.Tensor:
        mask = torch.rand_like(x).ge_(p).mul_(1.0 / (1.0 - p))
        ctx.save_for_backward(mask)
        ctx.channels_last = x.dim() == 4 and x.is_contiguous(memory_format=torch.channels_last)
        return x * mask

    @staticmethod
    def backward(ctx: Any, grad: torch.Tensor) -> tuple[torch.Tensor | None, ...]:
        (mask,) = ctx.saved_tensors
        if ctx.channels_last:
            grad = grad.contiguous(memory_format=torch.channels_last)
        return grad * mask, None


def dropout_mask(x: torch.Tensor, p: float) -> torch.Tensor:
    """Inverted dropout: each element kept with probability 1 − p and scaled by 1/(1 − p). The same
    values, bit for bit, as x · (uniform ≥ p) · 1/(1 − p) from the same uniforms."""
    if p == 0:
        return x
    if p == 1:
        return x * 0
    return _Dropout.apply(x, p)
