"""The composed models (IAE, XAE and XAE's ablations; method §14): every preset composes, passes its schema
and builds with the reference's parameter count; a part is a config choice; bad part arguments are one
line naming the part; one optimiser per part group; the streaming halves are the whole network; the
sweeps compose. The comparison with the XAE code's own modules is tests/test_xae_reference.py."""

from __future__ import annotations

import pytest
import torch

from addressee.config import _hydra_compose, compose
from addressee.errors import AddresseeError
from addressee.models.assembly import build_network
from addressee.models.blocks.faces import FaceCNN50
from addressee.models.blocks.temporal import RecurrentAttention
from addressee.models.network import AddresseeNet, count_parameters
from addressee.models.split import SequenceModel, split_network
from addressee.schemas import check
from addressee.training.build import build_module
from addressee.training.checks import check_config

#: Trainable parameters per preset, per part (face, pose, merge, temporal, classifier) — the XAE code's
#: modules have the same counts (tests/test_xae_reference.py).
PARAMETERS = {
    "iae": (666_224, 2_420, 0, 8_256, 723),
    "xae": (146_513, 17_705, 4_028, 25_026, 246),
    "no_vit": (697_064, 6_776, 25_638, 16_167, 192),
    "no_fvp": (2_385_196, 2_222, 0, 12_892, 309),
    "no_gru": (332_653, 2_189, 6_394, 4_512, 1_443),
    "vit_only": (75_375, 2_387, 0, 12_288, 2_127),
    "fvp_only": (698_606, 6_974, 23_057, 18_432, 2_091),
    "gru_only": (667_509, 2_519, 0, 34_233, 162),
}


def inputs(b: int = 2, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    """Store-format sequences: uint8 faces [B, 10, 50, 50, 3], poses [B, 10, 18, 3] in [−1, 1]."""
    g = torch.Generator().manual_seed(seed)
    faces = torch.randint(0, 256, (b, 10, 50, 50, 3), dtype=torch.uint8, generator=g)
    return faces, torch.rand((b, 10, 18, 3), generator=g) * 2 - 1


def net_of(model: str, *overrides: str) -> AddresseeNet:
    cfg = compose([f"model={model}", *overrides])
    torch.manual_seed(0)
    return build_network(cfg).eval()


@pytest.mark.parametrize("model", list(PARAMETERS))
def test_every_preset_composes_checks_and_builds(model):
    cfg = compose([f"model={model}"])
    check("train", cfg)
    check_config(cfg)
    net = net_of(model)
    parts = (net.face_encoder, net.pose_encoder, net.fusion.merge, net.fusion.temporal, net.head)
    assert tuple(count_parameters(p) for p in parts) == PARAMETERS[model]
    assert count_parameters(net) == sum(PARAMETERS[model])
    with torch.inference_mode():
        log_probs = SequenceModel(net)(*inputs())
    assert log_probs.shape == (2, 3)
    torch.testing.assert_close(log_probs.exp().sum(dim=1), torch.ones(2))


def test_presets_give_their_data_and_training_settings():
    xae = compose(["model=xae"])
    assert (xae.data.batch_size, xae.data.val_per_class, xae.trainer.max_epochs) == (16, 0, 8)
    assert xae.input._target_.endswith("FaceTransform50") and "_target_" not in xae.callbacks.stopping
    assert compose(["model=iae"]).trainer.max_epochs == 15
    paper = compose([])  # the 2023 model is the default, with its own protocol
    assert paper.model.name == "paper2023" and paper.data.batch_size == 10 and paper.trainer.max_epochs == 50


def test_a_part_is_a_config_choice():
    """IAE with XAE's recurrent attention: two parts swapped on the command line, sizes from their YAML."""
    net = net_of("iae", "model/temporal=recurrent_attention", "model/classifier=linear")
    assert isinstance(net.face_encoder, FaceCNN50) and isinstance(net.fusion.temporal, RecurrentAttention)
    assert net.fusion.temporal.query.in_features == 32 + 20 and net.head.out.in_features == 81
    slow_start = net_of("xae", "model.temporal.initial_state=random")
    assert slow_start.fusion.temporal.initial_state == "random"


@pytest.mark.parametrize(
    ("override", "where", "says"),
    [
        ("model.pose.out_features=20", "model", "give the pose encoder out_features=185"),
        ("+model.merge.bogus=1", "model.merge.bogus", "is not an argument of ModalityAttention; expected one of"),
        ("model.temporal.initial_state=noise", "model", "unknown initial_state 'noise'"),
        ("model.face.embed_dim=0", "model.face.embed_dim", "must be a whole number ≥ 1, not 0"),
        ("model.face.depth=2.5", "model.face.depth", "must be a whole number ≥ 1, not 2.5"),
        ("+model.temporal.in_features=3", "model.temporal.in_features", "is not an argument of"),
    ],
)
def test_bad_part_arguments_are_one_line_naming_the_part(override, where, says):
    with pytest.raises(AddresseeError) as info:
        check_config(compose(["model=xae", override]))
    err = info.value
    assert "\n" not in str(err) and err.where == where and says in err.problem, str(err)


def test_the_schema_refuses_a_bad_optimiser_group():
    for override, key in [
        ("model.optimizers.face.parts=[bogus]", "model.optimizers.face.parts"),
        ("model.optimizers.merge.optimizer.lr=-1", "model.optimizers.merge.optimizer.lr"),
        ("model.optimizers.pose.scheduler.gamma=0", "model.optimizers.pose.scheduler.gamma"),
    ]:
        with pytest.raises(AddresseeError) as info:
            check("train", compose(["model=xae", override]))
        assert info.value.where == key, str(info.value)


def test_one_optimiser_per_part_group_each_with_its_schedule():
    module = build_module(compose(["model=xae"]))
    optimizers, schedulers = module.configure_optimizers()
    got = [(type(o).__name__, o.param_groups[0]["lr"]) for o in optimizers]
    assert got == [("RMSprop", 3.791e-5), ("RMSprop", 1.17708e-3), ("RMSprop", 1.85e-3), ("Adam", 6.085e-5)]
    assert [s.gamma for s in schedulers] == [0.70807, 0.96882, 0.51241, 0.9274]
    taken = [id(p) for o in optimizers for g in o.param_groups for p in g["params"]]
    assert sorted(taken) == sorted(id(p) for p in module.net.parameters()) and len(set(taken)) == len(taken)
    optimizers[0].step()  # no gradients: nothing changes, but the scheduler may step after it
    schedulers[0].step()
    assert optimizers[0].param_groups[0]["lr"] == pytest.approx(3.791e-5 * 0.70807)


def test_a_parameter_in_no_group_or_two_is_refused():
    left_out = build_module(compose(["model=xae", "model.optimizers.temporal.parts=[fusion.temporal]"]))
    with pytest.raises(ValueError, match="in no optimiser group"):
        left_out.configure_optimizers()
    twice = build_module(compose(["model=xae", "model.optimizers.merge.parts=[fusion]"]))
    with pytest.raises(ValueError, match="in two optimiser groups"):
        twice.configure_optimizers()


def test_the_2023_model_keeps_its_two_optimisers():
    module = build_module(compose([]))
    optimizers, schedulers = module.configure_optimizers()
    assert [type(o).__name__ for o in optimizers] == ["SGD", "Adam"] and len(schedulers) == 2
    face = [p for n, p in module.net.named_parameters() if n.startswith("face_encoder.")]
    assert [id(p) for p in optimizers[0].param_groups[0]["params"]] == [id(p) for p in face]
    pose_only = build_module(compose(["fusion=pose"])).configure_optimizers()[0]
    assert [type(o).__name__ for o in pose_only] == ["Adam"]


def test_the_recurrent_attention_starts_from_zeros_or_draws_as_the_reference():
    x = torch.randn(3, 10, 185)
    zeros = RecurrentAttention(185).eval()
    torch.testing.assert_close(zeros(x), zeros(x))
    drawn = RecurrentAttention(185, initial_state="random").eval()
    drawn.load_state_dict(zeros.state_dict())
    assert not torch.equal(drawn(x), drawn(x))  # a new N(0, 1)/100 state on every call
    torch.manual_seed(5)
    first = drawn(x)
    torch.manual_seed(5)
    torch.testing.assert_close(drawn(x), first, rtol=0, atol=0)
    assert (drawn(x) - zeros(x)).abs().max() < 0.05  # a small state: a small change


@pytest.mark.parametrize("model", ["xae", "iae", "no_fvp"])
def test_the_streaming_halves_are_the_whole_network(model):
    net = net_of(model)
    encoder, temporal = split_network(net)
    faces, poses = inputs(3, seed=1)
    with torch.inference_mode():
        per_frame = encoder(faces.flatten(0, 1), poses.flatten(0, 1)).view(3, 10, -1)
        torch.testing.assert_close(temporal(per_frame), SequenceModel(net)(faces, poses), rtol=0, atol=1e-5)


def test_the_model_explains_itself():
    net = net_of("xae")
    faces, poses = inputs(2)
    with torch.inference_mode():
        out = net.explain(*SequenceModel(net).transform(faces, poses))
        whole = SequenceModel(net)(faces, poses)
    torch.testing.assert_close(out["log_probs"], whole)
    assert out["modality"].shape == (2, 10, 2) and out["frames"].shape == (2, 10)
    torch.testing.assert_close(out["modality"].sum(-1), torch.ones(2, 10))
    torch.testing.assert_close(out["frames"].sum(-1), torch.ones(2))
    assert out["face_attention"].shape == (2, 10, 144) and (out["face_attention"] >= 0).all()
    iae = net_of("iae").explain(*SequenceModel(net_of("iae")).transform(faces, poses))
    assert iae["modality"] is None and iae["frames"] is None and iae["face_attention"] is None


@pytest.mark.parametrize(
    ("sweep", "models", "seeds"),
    [("xae_protocol", "xae", "range(5)"), ("compare", "paper2023,iae,xae", "range(5)"),
     ("xae_ablations", "no_vit,no_fvp,no_gru,vit_only,fvp_only,gru_only", "range(5)")],
)  # fmt: skip
def test_the_sweeps_compose(sweep, models, seeds):
    cfg = _hydra_compose("config", [f"sweep={sweep}"], with_hydra=True)
    params = cfg.hydra.sweeper.params
    assert params.get("model", cfg.model.name) == models and params.seed == seeds and params.fold == "range(10)"
    assert cfg.sweep.name == sweep
    if sweep == "xae_protocol":  # two runs at once, one thread each: the faster layout on two cores
        assert "JoblibLauncher" in cfg.hydra.launcher._target_ and cfg.hydra.launcher.n_jobs == 2


@pytest.mark.slow
def test_train_py_trains_xae_logs_it_and_repeats_itself(tiny_data_overrides, tmp_path):
    """`python train.py model=xae` end to end with MLflow: the method §10 keys and the model's params and
    tags, its MLflow model predicting what SequenceModel predicts, and the same metrics a second time."""
    import mlflow
    import numpy as np
    from helpers import ONE_SHORT_EPOCH, new_store, run_train
    from mlflow import MlflowClient

    from addressee.data.store import SequenceStore
    from addressee.models import registry
    from addressee.models.loading import load_network

    uri = new_store(tmp_path / "mlflow.db")
    metrics = []
    for attempt in ("a", "b"):
        result = run_train(
            *tiny_data_overrides, *ONE_SHORT_EPOCH, "model=xae", f"output_dir={tmp_path / attempt}",
            "checkpoint.log_model=true", f"logger.artifact_location={tmp_path}/artifacts",
            "trainer.enable_progress_bar=false", env={"MLFLOW_TRACKING_URI": uri, "ADDRESSEE_OUTPUTS": str(tmp_path)},
        )  # fmt: skip
        assert result.returncode == 0, result.stderr[-3000:]
        assert "results — xae model, three_class head, fold 0" in result.stdout
    client = MlflowClient(uri)
    runs = client.search_runs([client.get_experiment_by_name("addressee").experiment_id], order_by=["start_time"])
    for run in runs:
        assert run.data.params["model"] == "xae" and run.data.tags["model"] == "xae"
        assert run.data.params["n_params"] == str(sum(PARAMETERS["xae"]))
        keys = ("test/sequence/f1_weighted", "test/utterance/f1_weighted", "test/first/f1_weighted", "test/sequences")
        assert all(k in run.data.metrics for k in keys)
        metrics.append({k: v for k, v in run.data.metrics.items() if k.startswith("test/")})
    assert metrics[0] == metrics[1]  # the same seed and config: the same scores
    model = registry.run_model(client, runs[0])
    assert model is not None
    mlflow.set_tracking_uri(uri)
    pyfunc = mlflow.pyfunc.load_model(f"models:/{model.model_id}")
    net = load_network(tmp_path / "a")
    faces, poses = SequenceStore(tiny_data_overrides[1].split("=", 1)[1]).take(np.arange(4))
    faces, poses = np.ascontiguousarray(faces), np.ascontiguousarray(poses, dtype=np.float32)
    with torch.inference_mode():
        expected = SequenceModel(net)(torch.from_numpy(faces), torch.from_numpy(poses)).exp().numpy()
    np.testing.assert_allclose(pyfunc.predict({"faces": faces, "poses": poses}).to_numpy(), expected, atol=1e-6)
    mlflow.set_tracking_uri(None)


def test_import_with_a_fresh_modality_attention_as_the_reference_scored_xae(tmp_path):
    """`--fresh-merge` keeps every tensor from the files but the modality attention's, which stays at a
    seeded fresh initialisation: what the XAE code's statistics script scored."""
    from addressee.models.loading import load_network
    from addressee.models.xae_checkpoints import export_checkpoints, import_checkpoints

    cfg = compose(["model=xae"])
    torch.manual_seed(7)  # "trained" weights: not the seed-0 initialisation the fresh attention gets
    net = build_network(cfg)
    export_checkpoints(net, tmp_path / "theirs")
    loaded = load_network(import_checkpoints(tmp_path / "theirs", tmp_path / "all", "xae")).state_dict()
    fresh = load_network(tmp_path / "theirs", fresh_merge=True).state_dict()  # their folder, imported on the fly
    trained = net.state_dict()
    for key, tensor in trained.items():
        assert torch.equal(loaded[key], tensor)
        assert torch.equal(fresh[key], tensor) != key.startswith("fusion.merge."), key
