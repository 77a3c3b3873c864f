"""A per-part roofline of one training step: where a step's time goes, how much arithmetic and memory
traffic each part needs, and how close each part comes to what this CPU can do.

    from roofline import measure_peaks, roofline_rows, print_roofline      (bench_train.py uses it)

Peaks are measured in the same run: a large bf16 and a large fp32 matrix product (the best a matmul
reaches here: AMX / AVX-512 through oneDNN) and a large tensor copy (memory bandwidth, read + write).

A part (a layer, or a group of layers such as the LSTM) is timed alone on the input it received in a real
forward pass of the network, in training mode and under the run's autocast: forward, then backward from a
random gradient of its output (the input's gradient only where the input needed one in the network, as
the first convolution's does not). Its FLOPs are torch's own count (`torch.utils.flop_counter`: matrix
products and convolutions, forward and backward); its bytes are the sum, over every aten operation it
runs that is not a view, of the bytes of the tensors the operation reads and writes — the traffic of an
unfused implementation with no cache reuse between operations, an upper bound on what must reach memory
and the figure a fused kernel lowers. The roof is min(peak FLOP/s, FLOP/byte × bandwidth); `of roof` is the
achieved FLOP/s (or, for a part with no matrix arithmetic, bytes/s) over it.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass

import torch
from timing import median_ms
from torch import nn
from torch.utils._python_dispatch import TorchDispatchMode
from torch.utils.flop_counter import FlopCounterMode


def median_s(fn: Callable[[], object], repeats: int = 7, warm_up: int = 2) -> float:
    return median_ms(fn, repeats, warm_up) / 1000


@dataclass(frozen=True)
class Peaks:
    bf16_flops: float  # FLOP/s of a large bf16 matmul
    fp32_flops: float
    bandwidth: float  # bytes/s of a large copy (read + write)

    def flops(self, dtype: torch.dtype) -> float:
        return self.bf16_flops if dtype == torch.bfloat16 else self.fp32_flops


def measure_peaks(n: int = 2048, copy_mb: int = 512) -> Peaks:
    """This CPU's matmul peaks (bf16 and fp32, n×n by n×n) and copy bandwidth, with the threads torch uses."""
    rates = {}
    for dtype in (torch.bfloat16, torch.float32):
        a, b = torch.randn(n, n, dtype=dtype), torch.randn(n, n, dtype=dtype)
        rates[dtype] = 2 * n**3 / median_s(lambda a=a, b=b: a @ b, repeats=5)
    src = torch.empty(copy_mb * 2**20 // 4, dtype=torch.float32).normal_()
    dst = torch.empty_like(src)
    bandwidth = 2 * src.nbytes / median_s(lambda: dst.copy_(src), repeats=5)
    return Peaks(rates[torch.bfloat16], rates[torch.float32], bandwidth)


class BytesMoved(TorchDispatchMode):
    """Bytes read and written by every aten operation run under it that is not a view."""

    def __init__(self) -> None:
        super().__init__()
        self.bytes = 0

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        out = func(*args, **(kwargs or {}))
        if not func.is_view and func not in _FREE:
            self.bytes += _nbytes(args) + _nbytes(kwargs) + _nbytes(out)
        return out


_FREE = {torch.ops.aten.detach.default, torch.ops.aten.alias.default, torch.ops.aten.empty.memory_format}


def _nbytes(x) -> int:
    if isinstance(x, torch.Tensor):
        return x.numel() * x.element_size()
    if isinstance(x, list | tuple):
        return sum(_nbytes(v) for v in x)
    if isinstance(x, dict):
        return sum(_nbytes(v) for v in x.values())
    return 0


@contextmanager
def counted() -> Iterator[tuple[FlopCounterMode, BytesMoved]]:
    flops, moved = FlopCounterMode(display=False), BytesMoved()
    with flops, moved:
        yield flops, moved


@dataclass
class Row:
    part: str
    forward_s: float
    backward_s: float
    flops: int  # forward + backward
    bytes: int
    dtype: torch.dtype

    @property
    def seconds(self) -> float:
        return self.forward_s + self.backward_s

    def achieved(self, peaks: Peaks) -> tuple[float, float, str]:
        """(achieved GFLOP/s, fraction of the roof, what bounds it) — a part without matrix arithmetic
        is measured against bandwidth alone."""
        if self.seconds <= 0:
            return 0.0, 0.0, "-"
        if self.flops == 0:
            return 0.0, self.bytes / self.seconds / peaks.bandwidth, "memory"
        peak = peaks.flops(self.dtype)
        intensity = self.flops / max(self.bytes, 1)
        roof = min(peak, intensity * peaks.bandwidth)
        rate = self.flops / self.seconds
        return rate / 1e9, rate / roof, "compute" if roof == peak else "memory"


def _leaf(x, needs_grad: bool):
    if isinstance(x, torch.Tensor):
        return x.detach().requires_grad_(needs_grad and x.is_floating_point())
    return x


def part_row(name: str, part: nn.Module, inputs: tuple, autocast: torch.dtype | None, repeats: int = 5) -> Row:
    """`part` alone on `inputs` (as captured, with their in-network `requires_grad`): forward and backward
    times, FLOPs and bytes."""
    cast = (lambda: torch.autocast("cpu", dtype=autocast)) if autocast else nullcontext

    def forward():
        with cast():
            out = part(*inputs)
        return out[0] if isinstance(out, tuple) else out

    probe = forward()
    grad = torch.randn_like(probe)
    forward_s = median_s(forward, repeats)

    def backward_once():
        out = forward()
        start = time.perf_counter()
        out.backward(grad)
        return time.perf_counter() - start

    backward_once()
    backward_s = statistics.median(backward_once() for _ in range(repeats))
    with counted() as (f_count, f_bytes):
        out = forward()
    with counted() as (b_count, b_bytes):
        out.backward(grad)
    part.zero_grad(set_to_none=True)
    dtype = autocast or torch.float32
    flops = f_count.get_total_flops() + b_count.get_total_flops() or lstm_flops(part, inputs)
    return Row(name, forward_s, backward_s, flops, f_bytes.bytes + b_bytes.bytes, dtype)


def lstm_flops(part: nn.Module, inputs: tuple) -> int:
    """Forward + backward FLOPs of the LSTMs in `part` (torch's counter does not see the fused CPU LSTM):
    per step and sequence 2·4H·(I + H) forward, twice that backward."""
    total = 0
    for m in part.modules():
        if isinstance(m, nn.LSTM) and inputs and isinstance(inputs[0], torch.Tensor):
            b, t = inputs[0].shape[:2] if m.batch_first else inputs[0].shape[1::-1]
            per_step = sum(2 * 4 * m.hidden_size * (size + m.hidden_size) for size in _layer_inputs(m))
            total += 3 * per_step * b * t * (2 if m.bidirectional else 1)
    return total


def _layer_inputs(m: nn.LSTM) -> list[int]:
    return [m.input_size] + [m.hidden_size * (2 if m.bidirectional else 1)] * (m.num_layers - 1)


def capture_inputs(net: nn.Module, parts: dict[str, nn.Module], run: Callable[[], object]) -> dict[str, tuple]:
    """The inputs each of `parts` receives while `run()` runs the network, as leaves with the
    `requires_grad` they had there."""
    seen: dict[str, tuple] = {}

    def hook(name):
        def keep(module, args):
            seen[name] = tuple(_leaf(a, isinstance(a, torch.Tensor) and a.requires_grad) for a in args)

        return keep

    handles = [module.register_forward_pre_hook(hook(name)) for name, module in parts.items()]
    try:
        run()
    finally:
        for h in handles:
            h.remove()
    missing = set(parts) - set(seen)
    if missing:
        raise RuntimeError(f"parts {sorted(missing)} did not run in the network's forward pass")
    return seen


def transform_row(name: str, transform: Callable[[], object], repeats: int = 5) -> Row:
    """A step of data work with no gradient (the input transform): its time and bytes."""
    seconds = median_s(transform, repeats)
    with counted() as (flops, moved):
        transform()
    return Row(name, seconds, 0.0, flops.get_total_flops(), moved.bytes, torch.float32)


def optimizer_row(optimizers: list[torch.optim.Optimizer], repeats: int = 5) -> Row:
    """One step of every optimiser, on the gradients the parameters hold."""

    def step():
        for opt in optimizers:
            opt.step()

    seconds = median_s(step, repeats, warm_up=1)
    with counted() as (flops, moved):
        step()
    return Row("optimiser step", seconds, 0.0, flops.get_total_flops(), moved.bytes, torch.float32)


def print_roofline(rows: list[Row], peaks: Peaks, title: str, whole: dict[str, float] | None = None) -> None:
    print(
        f"\n{title}\npeaks measured here: bf16 matmul {peaks.bf16_flops / 1e9:.0f} GFLOP/s, fp32 matmul "
        f"{peaks.fp32_flops / 1e9:.0f} GFLOP/s, copy {peaks.bandwidth / 1e9:.1f} GB/s"
    )
    columns = f"{'part':<40}{'fwd ms':>8}{'bwd ms':>8}{'share':>7}{'GFLOP':>8}{'MB':>8}{'FLOP/B':>8}{'GFLOP/s':>9}"
    print(columns + f"{'% peak':>8}{'% roof':>8}  bound")
    total = sum(r.seconds for r in rows)
    for r in rows:
        rate, of_roof, bound = r.achieved(peaks)
        share = f"{100 * r.seconds / total:6.1f}%"
        of_peak = f"{100 * rate * 1e9 / peaks.flops(r.dtype):7.1f}%" if r.flops else f"{'-':>8}"
        intensity = f"{r.flops / max(r.bytes, 1):8.1f}" if r.flops else f"{'-':>8}"
        print(
            f"{r.part:<40}{1000 * r.forward_s:8.1f}{1000 * r.backward_s:8.1f}{share}"
            f"{r.flops / 1e9:8.2f}{r.bytes / 1e6:8.0f}{intensity}{rate:9.0f}{of_peak}{100 * of_roof:7.1f}%  {bound}"
        )
    flops = sum(r.flops for r in rows)
    forward, backward = 1000 * sum(r.forward_s for r in rows), 1000 * sum(r.backward_s for r in rows)
    moved = sum(r.bytes for r in rows) / 1e6
    print(
        f"{'sum of parts':<40}{forward:8.1f}{backward:8.1f}{'':>7}{flops / 1e9:8.2f}{moved:8.0f}{'':>8}"
        f"{flops / total / 1e9:9.0f}"
    )
    if whole:
        print("whole step, measured together: " + ", ".join(f"{k} {1000 * v:.0f} ms" for k, v in whole.items()))
