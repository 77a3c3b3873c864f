from __future__ import annotations

import pandas as pd
import pytest
import torch
from helpers import FAST, new_store, run_train, train_command
from launcher import run_python
from mlflow import MlflowClient

from addressee.config import compose
from addressee.evaluation.metrics import f1_weighted
from addressee.training import build
from addressee.training.build import build_datamodule, build_module
from addressee.training.callbacks import PaperEarlyStopping
from addressee.training.run import train

STABLE_METRICS = [
    "test/sequence/f1_weighted",
    "test/utterance/f1_weighted",
    "test/first/f1_weighted",
    "test/incremental/0.8s/f1_weighted",
    "test/incremental/1.6s/f1_weighted",
    "test/incremental/2.4s/f1_weighted",
    "test/incremental/over2.4s/f1_weighted",
    *[f"test/sequence/{c}/{m}" for c in ("ROBOT", "LEFT", "RIGHT") for m in ("precision", "recall", "f1")],
    "train/loss",
    "val/loss",
    "val/acc",
]


@pytest.fixture(scope="module")
def hydra_run(tiny_data_overrides, tmp_path_factory):
    """Two optimisation steps of the paper's model, at the paper's face size, through the real `python train.py`."""
    out = tmp_path_factory.mktemp("run")
    result = run_train(
        *tiny_data_overrides,
        *FAST,
        "input.image_size=160",  # the paper's network, 91.7 M parameters (checked below)
        "fold=2",  # slot 2 has utterances of 3+ sequences: every time bucket is scored
        f"logger.artifact_location={out}/artifacts",
        env={"MLFLOW_TRACKING_URI": new_store(out / "mlflow.db"), "ADDRESSEE_OUTPUTS": str(out)},
        cwd=out,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    return out, result.stdout


@pytest.mark.slow
def test_hydra_run_prints_results(hydra_run):
    out, stdout = hydra_run
    assert "results — intermediate fusion, three_class head, fold 2" in stdout
    assert "make ui" in stdout
    assert not list(out.rglob("*.ckpt")) and not list(out.rglob("weights.pt"))  # checkpoint.save=false: no weights


@pytest.mark.slow
def test_mlflow_run_holds_spec_keys_and_predictions(hydra_run, tmp_path):
    out, _ = hydra_run
    client = MlflowClient(f"sqlite:///{out}/mlflow.db")
    experiment = client.get_experiment_by_name("addressee")
    (run,) = client.search_runs([experiment.experiment_id])
    assert run.info.status == "FINISHED"
    params = run.data.params
    assert {k: params[k] for k in ("fusion", "head", "fold", "seed", "data")} == {
        "fusion": "intermediate",
        "head": "three_class",
        "fold": "2",
        "seed": "0",
        "data": "store",
    }
    assert params["n_params"] == "91706749" and params["git_commit"]
    missing = [k for k in STABLE_METRICS if k not in run.data.metrics]
    assert not missing
    assert all(0.0 <= run.data.metrics[k] <= 1.0 for k in STABLE_METRICS if k.startswith("test/"))
    assert run.data.metrics["artifacts/bytes"] > 0
    path = client.download_artifacts(run.info.run_id, "predictions.csv", str(tmp_path))
    table = pd.read_csv(path)
    expected = [
        "slot",
        "speaker",
        "utterance",
        "position",
        "label",
        "prediction",
        "prob_ROBOT",
        "prob_LEFT",
        "prob_RIGHT",
    ]
    assert table.columns.tolist() == expected
    assert (table["slot"] == "slot02").all()
    recomputed = f1_weighted(table["label"], table["prediction"], ("ROBOT", "LEFT", "RIGHT"))
    assert recomputed == pytest.approx(run.data.metrics["test/sequence/f1_weighted"], abs=1e-6)
    assert {a.path for a in client.list_artifacts(run.info.run_id)} >= {
        "predictions.csv",
        "confusion.png",
        "config.yaml",
    }


@pytest.mark.parametrize("fast_bf16", [True, False])
def test_cpu_fast_trains_in_bf16_only_where_the_cpu_has_fast_bf16(monkeypatch, capsys, tmp_path, fast_bf16):
    monkeypatch.setattr(build, "has_fast_bf16", lambda: fast_bf16)
    cfg = compose(["trainer=cpu_fast"])
    build.native_precision(cfg)
    assert cfg.trainer.precision == ("bf16-mixed" if fast_bf16 else "32-true")
    said = capsys.readouterr().out
    assert ("bf16-mixed → 32-true: this CPU has no fast bf16" in said) != fast_bf16
    explicit = compose(["trainer=cpu", "trainer.precision=bf16-mixed"])  # asked for by name: kept
    build.native_precision(explicit)
    assert explicit.trainer.precision == "bf16-mixed"
    assert build.build_trainer(cfg, [], False, tmp_path).precision == cfg.trainer.precision  # not a Trainer argument


@pytest.mark.slow
@pytest.mark.parametrize("trainer", ["cpu", "cpu_fast"])  # fp32 and bf16, both with fused optimiser steps
def test_same_seed_same_metrics(tiny_data_overrides, tmp_path, trainer):
    """Twice the same, and the same again with torch's fill of new tensors switched on (NaN in every new
    tensor: a kernel that read memory it never wrote would change the metrics or make them NaN)."""

    def run(name, fill=False):
        cfg = compose(
            [
                *tiny_data_overrides,
                *FAST,
                f"trainer={trainer}",
                "trainer.limit_test_batches=2",
                f"trainer.fill_uninitialized_memory={str(fill).lower()}",
                "logger=none",
                f"output_dir={tmp_path / name}",
                "trainer.enable_progress_bar=false",
            ]
        )
        return train(cfg)

    a, b, filled = run("a"), run("b"), run("filled", fill=True)
    keys = [k for k in a if k.startswith("test/")]
    assert keys and {k: a[k] for k in keys} == {k: b[k] for k in keys} == {k: filled[k] for k in keys}
    assert a["val/loss"] == b["val/loss"] == filled["val/loss"]


@pytest.mark.slow
def test_best_weights_option_tests_a_checkpoint(tiny_data_overrides, tmp_path):
    cfg = compose(
        [
            *tiny_data_overrides,
            "fusion=pose",
            "head=binary",
            "trainer.max_epochs=2",
            "logger=none",
            "callbacks/checkpoint=best",
            f"output_dir={tmp_path}",
            "trainer.enable_progress_bar=false",
        ]
    )
    scores = train(cfg)
    assert list((tmp_path / "checkpoints").glob("best*.ckpt"))
    assert "test/sequence/specificity" in scores and "test/sequence/ADDRESSED/f1" in scores
    assert (tmp_path / "weights.pt").is_file()  # checkpoint.save defaults to true


def test_paper_early_stopping_counts_consecutive_rises():
    class Trainer:
        sanity_checking, should_stop, callback_metrics = False, False, {}

    rule, trainer = PaperEarlyStopping(patience=3), Trainer()
    stopped_at = None
    for epoch, loss in enumerate([1.0, 0.9, 1.0, 1.1, 0.95, 1.0, 1.05, 1.2, 0.1]):
        trainer.callback_metrics = {"val/loss": torch.tensor(loss)}
        rule.on_validation_end(trainer, None)
        if trainer.should_stop and stopped_at is None:
            stopped_at = epoch
    # rises at epochs 2, 3 (then a fall resets), 5, 6, 7 → the third consecutive rise is epoch 7
    assert stopped_at == 7


def test_two_optimisers_split_the_parameters():
    def optimisers(fusion):
        module = build_module(compose([f"fusion={fusion}"]))
        opts, schedulers = module.configure_optimizers()
        return module.net, opts, schedulers

    net, (sgd, adam), (s1, s2) = optimisers("intermediate")
    assert isinstance(sgd, torch.optim.SGD) and isinstance(adam, torch.optim.Adam)
    assert sgd.defaults["momentum"] == 0.9 and sgd.defaults["weight_decay"] == 5e-3 and adam.defaults["lr"] == 1e-3
    face = {id(p) for p in net.face_encoder.parameters()}
    assert {id(p) for p in sgd.param_groups[0]["params"]} == face
    assert not face & {id(p) for p in adam.param_groups[0]["params"]}
    assert len(sgd.param_groups[0]["params"]) + len(adam.param_groups[0]["params"]) == len(list(net.parameters()))
    assert s1.step_size == 40 and s1.gamma == 0.1
    _, opts, _ = optimisers("pose")
    assert len(opts) == 1 and isinstance(opts[0], torch.optim.Adam)  # no face encoder: Adam only


def test_gpu_trainer_composes():
    cfg = compose(["trainer=gpu", "experiment=paper", "fusion=late", "head=binary", "fold=3"])
    assert cfg.trainer.accelerator == "gpu" and cfg.trainer.precision == "bf16-mixed"
    assert cfg.trainer.max_epochs == 50 and cfg.callbacks.stopping._target_.endswith("PaperEarlyStopping")
    assert "_target_" not in cfg.callbacks.checkpoint  # the last epoch's weights are tested (method §7)
    assert cfg.fusion.name == "late" and cfg.head.name == "binary" and cfg.data.labeling == "binary"


@pytest.mark.slow
def test_help_lists_the_groups():
    result = run_python(*train_command("--help")[1:])
    assert result.returncode == 0
    for group in ("data:", "fusion:", "head:", "trainer:", "logger:", "experiment:"):
        assert group in result.stdout


@pytest.mark.slow
def test_full_state_checkpoint_resumes(tiny_data_overrides, tmp_path):
    common = [*tiny_data_overrides, "fusion=pose", "logger=none", "trainer.enable_progress_bar=false"]
    train(compose([*common, "trainer.max_epochs=1", "checkpoint.full_state=true", f"output_dir={tmp_path / 'a'}"]))
    (last,) = (tmp_path / "a" / "checkpoints").glob("last*.ckpt")
    state = torch.load(last, weights_only=False)
    assert state["optimizer_states"]  # optimiser state is kept when asked for
    # Resuming a finished 1-epoch run with max_epochs=1 trains nothing more: the tested weights are the
    # checkpoint's (a run that silently restarted would train a fresh epoch and differ).
    resumed = train(
        compose([*common, "trainer.max_epochs=1", f"checkpoint.resume_from={last}", f"output_dir={tmp_path / 'b'}"])
    )
    weights = torch.load(tmp_path / "b" / "weights.pt")
    for name, value in weights.items():
        assert torch.equal(value, state["state_dict"][f"net.{name}"])
    assert resumed["epochs"] == 1


@pytest.mark.slow
def test_reference_late_fusion_trains_only_the_cnns(tiny_data_overrides):
    """`optim=reference_late` (method §12): over a real training step the two CNNs move while the LSTMs, their
    projections, the merge layer and the head keep their initial weights, bit for bit."""
    cfg = compose([*tiny_data_overrides, "fusion=late", "optim=reference_late"])
    dm, module = build_datamodule(cfg, quiet=True), build_module(cfg)
    dm.setup("fit")
    before = {name: p.detach().clone() for name, p in module.net.named_parameters()}
    trainer = pl_trainer(max_steps=1)
    trainer.fit(module, train_dataloaders=dm.train_dataloader())
    after = dict(module.net.named_parameters())
    moved = {name for name in before if not torch.equal(before[name], after[name].detach())}
    frozen = {name for name in before if name.startswith(("fusion.", "head."))}
    assert frozen and not moved & frozen  # bit-identical
    assert moved == set(before) - frozen  # every CNN tensor moved
    paper = build_module(compose(["fusion=late"]))
    assert sum(len(g["params"]) for o in paper.configure_optimizers()[0] for g in o.param_groups) == len(before)


def pl_trainer(**kwargs):
    from lightning import Trainer

    return Trainer(
        accelerator="cpu",
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        limit_val_batches=0,
        **kwargs,
    )
