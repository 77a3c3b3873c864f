"""Fused optimiser steps in every preset, the same update as the per-parameter loop to float rounding, and
freed memory kept for the next step (docs/training.md#fused-optimiser-steps-and-kept-memory)."""

from __future__ import annotations

import inspect
import subprocess
import sys
import textwrap

import pytest
import torch
from helpers import ONE_SHORT_EPOCH

from addressee.config import compose
from addressee.errors import AddresseeError
from addressee.paths import PROJECT_DIR
from addressee.training import memory
from addressee.training.build import build_datamodule, build_module, build_trainer
from addressee.training.checks import check_config
from addressee.training.memory import KeptMemory, glibc

#: Every model preset: the 2023 model (conf/optim) and each composed one (its own optimiser groups).
MODELS = ["model=paper2023"] + [f"model={p.stem}" for p in sorted((PROJECT_DIR / "conf/model").glob("*.yaml"))
                                if p.stem != "paper2023"]  # fmt: skip


def optimizers(overrides: list[str]) -> list[torch.optim.Optimizer]:
    configured = build_module(compose(overrides)).configure_optimizers()
    return list(configured[0] if isinstance(configured, tuple) else configured)


@pytest.mark.parametrize("model", MODELS)
def test_every_preset_steps_fused_where_torch_has_it(model):
    """SGD, Adam and AdamW take the fused kernel; RMSprop, which has none, the multi-tensor one."""
    for opt in optimizers([model, "optim=reference_late"] if model == "model=paper2023" else [model]):
        if "fused" in inspect.signature(type(opt)).parameters:
            assert opt.defaults["fused"], f"{model}: {type(opt).__name__} is not fused"
        else:
            assert opt.defaults["foreach"], f"{model}: {type(opt).__name__} is neither fused nor foreach"


def _steps(kind, fused: bool, steps: int = 6, **options) -> list[torch.Tensor]:
    torch.manual_seed(0)
    net = torch.nn.Sequential(torch.nn.Linear(37, 64), torch.nn.LeakyReLU(), torch.nn.Linear(64, 5))
    opt = kind(net.parameters(), **options, **({"fused": True} if fused else {"foreach": False}))
    data = torch.Generator().manual_seed(1)
    for _ in range(steps):
        x, y = torch.randn(16, 37, generator=data), torch.randint(0, 5, (16,), generator=data)
        opt.zero_grad()
        torch.nn.functional.cross_entropy(net(x), y).backward()
        opt.step()
    return [p.detach().clone() for p in net.parameters()]


@pytest.mark.parametrize(
    "kind, options",
    [
        (torch.optim.SGD, {"lr": 1e-2, "momentum": 0.9, "weight_decay": 5e-3}),  # the paper's face optimiser
        (torch.optim.Adam, {"lr": 1e-3}),  # the paper's other one, the follow-up models' temporal one
        (torch.optim.AdamW, {"lr": 1e-3, "weight_decay": 1e-2}),
    ],
)
def test_fused_step_is_the_loop_step_to_float_rounding(kind, options):
    fused, loop = _steps(kind, True, **options), _steps(kind, False, **options)
    start = _steps(kind, False, steps=0, **options)
    for a, b, s in zip(fused, loop, start, strict=True):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)
        assert not torch.equal(a, s)  # both moved the weights


@pytest.mark.slow
def test_fused_training_is_the_loop_training_to_float_rounding(tiny_data_overrides, tmp_path):
    """Two steps of the 2023 model through its own module and Trainer settings, fused and not."""

    def weights(fused: str):
        overrides = [*tiny_data_overrides, *ONE_SHORT_EPOCH, "input.image_size=48", f"optim.face.fused={fused}",
                     f"optim.other.fused={fused}", "logger=none", "trainer.enable_progress_bar=false"]  # fmt: skip
        cfg = compose(overrides)
        torch.manual_seed(cfg.seed)
        module, dm = build_module(cfg), build_datamodule(cfg, quiet=True)
        build_trainer(cfg, [], False, tmp_path / fused).fit(module, datamodule=dm)
        return {n: p.detach().clone() for n, p in module.net.named_parameters()}

    fused, loop = weights("true"), weights("false")
    for name in fused:
        torch.testing.assert_close(fused[name], loop[name], rtol=1e-5, atol=1e-6, msg=name)


@pytest.mark.parametrize(
    "overrides, problem",
    [
        (["+model.optimizers.pose.optimizer.fused=true", "model.optimizers.pose.optimizer.foreach=false"],
         "model.optimizers.pose.optimizer.fused: is true but torch.optim.RMSprop has no fused implementation"),
        (["+model.optimizers.temporal.optimizer.foreach=true"],
         "model.optimizers.temporal.optimizer.fused: is true beside foreach: true"),
        (["+optim.face.foreach=true"], "optim.face.fused: is true beside foreach: true"),
    ],
)  # fmt: skip
def test_a_fused_step_torch_lacks_is_one_clear_line(overrides, problem):
    model = [] if overrides[0].startswith("+optim") else ["model=iae"]
    with pytest.raises(AddresseeError) as err:
        check_config(compose([*model, *overrides]))
    assert str(err.value).startswith(problem) and "\n" not in str(err.value)


PROBE = textwrap.dedent(
    """
    import resource, sys, torch
    from addressee.training.memory import give_back_memory, keep_freed_memory

    def rss_mb():
        return int(open("/proc/self/statm").read().split()[1]) * 4096 >> 20

    if sys.argv[1] == "keep":
        assert keep_freed_memory()
    for _ in range(30):  # the heap settles: the first blocks are carved up by small allocations around them
        torch.ones(64 << 18)  # 64 MB: a block glibc would give its own mapping
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(10):
        torch.ones(64 << 18)
    faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before
    held = rss_mb()
    assert give_back_memory()
    print(faults, held - rss_mb())
    """
)


@pytest.mark.slow
def test_kept_memory_is_reused_then_given_back():
    """Ten 64 MB tensors one after another, once the heap has settled: 10 × 16,384 fresh pages without
    the setting, ~none with it; and what the heap kept goes back to the kernel when training ends
    (glibc, as on every Linux machine the project runs on; elsewhere the setting does nothing)."""
    assert glibc() is not None

    def probe(mode: str) -> tuple[int, int]:
        done = subprocess.run([sys.executable, "-c", PROBE, mode], capture_output=True, text=True, check=True)
        faults, returned_mb = done.stdout.split()
        return int(faults), int(returned_mb)

    assert probe("default")[0] > 100_000
    faults, returned_mb = probe("keep")
    assert faults < 1_000 and returned_mb >= 64  # at least the last block's pages left the process


@pytest.mark.slow
def test_a_run_that_raises_gives_the_memory_back(tiny_data_overrides, tmp_path, monkeypatch):
    """Lightning skips the teardown hooks when a step raises; the setting must not outlive the run."""
    given_back, real = [], memory.give_back_memory
    monkeypatch.setattr(memory, "give_back_memory", lambda: given_back.append(real()))
    cfg = compose([*tiny_data_overrides, *ONE_SHORT_EPOCH, "fusion=pose", "logger=none",
                   "trainer.enable_progress_bar=false"])  # fmt: skip
    module, dm = build_module(cfg), build_datamodule(cfg, quiet=True)

    def fail(*args, **kwargs):
        raise RuntimeError("a step that fails")

    monkeypatch.setattr(module, "training_step", fail)
    with pytest.raises(RuntimeError, match="a step that fails"):
        build_trainer(cfg, [], False, tmp_path).fit(module, datamodule=dm)
    assert given_back == [True]


def test_every_trainer_keeps_memory_while_it_runs_and_only_then():
    cfg = compose(["logger=none"])
    trainer = build_trainer(cfg, [], False, PROJECT_DIR / "outputs")
    assert any(isinstance(c, KeptMemory) for c in trainer.callbacks)
    cfg = compose(["logger=none", "trainer.keep_freed_memory=false"])
    assert not any(isinstance(c, KeptMemory) for c in build_trainer(cfg, [], False, PROJECT_DIR / "outputs").callbacks)


def test_deterministic_trainers_leave_new_tensors_unfilled_unless_asked():
    cfg = compose(["logger=none"])
    assert cfg.trainer.deterministic
    build_trainer(cfg, [], False, PROJECT_DIR / "outputs")
    assert torch.are_deterministic_algorithms_enabled()
    assert not torch.utils.deterministic.fill_uninitialized_memory
    try:
        filled = compose(["logger=none", "trainer.fill_uninitialized_memory=true"])
        build_trainer(filled, [], False, PROJECT_DIR / "outputs")
        assert torch.utils.deterministic.fill_uninitialized_memory
        assert torch.isnan(torch.empty(4)).all()  # torch's fill: NaN in every new float tensor
    finally:
        torch.utils.deterministic.fill_uninitialized_memory = False
