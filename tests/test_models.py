from __future__ import annotations

import pytest
import torch
from omegaconf import OmegaConf

from addressee.config import compose
from addressee.errors import AddresseeError
from addressee.labels import CLASSES
from addressee.models import build_model, build_network, count_parameters
from addressee.models.assembly import FUSIONS
from addressee.models.loading import load_network

# method §6, trainable parameters: (3-class, binary)
EXPECTED = {
    "intermediate": (91_706_749, 91_706_620),
    "late": (90_869_373, 90_869_244),
    "face": (90_512_097, 90_511_968),
    "pose": (324_767, 324_638),
}


@pytest.mark.parametrize("fusion", list(FUSIONS))
@pytest.mark.parametrize("head", list(CLASSES))
def test_parameter_counts(fusion, head):
    with torch.device("meta"):  # shapes only: no 90 M weights drawn
        net = build_model(fusion, head)
    assert count_parameters(net) == EXPECTED[fusion][0 if head == "three_class" else 1]


def test_encoder_counts():
    with torch.device("meta"):
        net = build_model("intermediate", "three_class")
    assert count_parameters(net.face_encoder) == 88_209_630
    assert count_parameters(net.pose_encoder) == 6_812


@pytest.fixture(scope="module")
def batch():
    g = torch.Generator().manual_seed(0)
    return torch.randn(2, 10, 3, 160, 160, generator=g), torch.randn(2, 10, 1, 18, 3, generator=g)


@pytest.mark.parametrize("fusion", list(FUSIONS))
@pytest.mark.parametrize("head", list(CLASSES))
def test_forward_shapes_and_none_modality(fusion, head, batch):
    torch.manual_seed(0)
    net = build_model(fusion, head).eval()
    faces, poses = batch
    with torch.no_grad():
        out = net(faces, poses)
        assert out.shape == (2, len(CLASSES[head]))
        torch.testing.assert_close(out.exp().sum(dim=1), torch.ones(2))  # log-probabilities
        if fusion == "pose":
            torch.testing.assert_close(net(None, poses), out)
        if fusion == "face":
            torch.testing.assert_close(net(faces, None), out)


def test_overrides_reach_the_fusion():
    net = build_model("intermediate", "three_class", pose_repeat=1, hidden=64)
    assert net.fusion.temporal.lstm.input_size == 578 + 20 and net.fusion.temporal.lstm.hidden_size == 64
    small = build_model("face", "binary", image_size=80)  # the flatten size follows the input size
    assert small(torch.randn(1, 10, 3, 80, 80), None).shape == (1, 2)


def test_unknown_fusion():
    with pytest.raises(ValueError, match="unknown fusion 'attention'"):
        build_model("attention", "three_class")


def test_the_fusions_are_the_files_of_their_config_group():
    assert FUSIONS == ("face", "intermediate", "late", "pose")


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (
            ["fusion=face", "model.pose={_target_: addressee.models.blocks.poses.PoseCNN}"],
            r"^model.pose: is set, but the merge FaceOnly does not use the pose",
        ),
        (
            ["fusion=intermediate", "model.pose=null"],
            r"^model.pose: is null, but the merge RepeatConcat uses the pose$",
        ),
        (["model.merge.pose_repeat=0"], r"^model.merge.pose_repeat: must be a whole number ≥ 1, not 0$"),
        (
            ["+model.temporal.hiden=3"],
            r"^model.temporal.hiden: is not an argument of LSTMLast; expected one of hidden, out$",
        ),
        (["input.image_size=20"], r"^model.face: image_size 20 is below the face CNN's minimum of 26 pixels"),
    ],
)
def test_parts_that_do_not_fit_are_refused_in_one_line(overrides, message):
    with pytest.raises(AddresseeError, match=message):
        build_network(compose(overrides), check_only=True)


def test_the_meta_check_builds_nothing_real():
    """The check a run makes before anything else allocates no weights and draws no random numbers."""
    torch.manual_seed(0)
    before = torch.random.get_rng_state()
    net = build_network(compose([]), check_only=True)
    assert {p.device.type for p in net.parameters()} == {"meta"}
    assert torch.equal(torch.random.get_rng_state(), before)


def test_channels_last_face_encoder_computes_the_same():
    """The fast path's memory format changes the layout, not the numbers or the state dict."""
    torch.manual_seed(0)
    plain = build_model("face", "three_class", image_size=64).eval()
    fast = build_model("face", "three_class", image_size=64).eval()
    fast.load_state_dict(plain.state_dict())
    fast.face_encoder.use_channels_last()
    assert fast.face_encoder.features[0].weight.is_contiguous(memory_format=torch.channels_last)
    faces = torch.randn(2, 10, 3, 64, 64)
    with torch.inference_mode():
        assert torch.allclose(plain(faces, None), fast(faces, None), atol=1e-5)
    assert all(torch.equal(v, plain.state_dict()[k]) for k, v in fast.state_dict().items())


def _saved(folder, cfg, state):
    folder.mkdir()
    OmegaConf.save(cfg, folder / "config.yaml")
    torch.save(state, folder / "weights.pt")
    return folder


def test_a_2023_run_saved_before_the_networks_had_parts_loads_as_it_was(tmp_path):
    """A run folder as earlier versions wrote it: `fusion.name` + `fusion.params` and no parts in its config,
    the head's weights as `head.1.*` and the late fusion's as `fusion.face|pose|merge.*`."""
    torch.manual_seed(0)
    net = build_model("late", "binary", image_size=32, pose_hidden=64).eval()
    old = {"head.out.": "head.1.", "fusion.temporal.face.": "fusion.face.", "fusion.temporal.pose.": "fusion.pose.",
           "fusion.temporal.merge.": "fusion.merge."}  # fmt: skip
    state = {}
    for key, tensor in net.state_dict().items():
        prefix = next((p for p in old if key.startswith(p)), None)
        state[old[prefix] + key[len(prefix) :] if prefix else key] = tensor
    assert "head.1.weight" in state and "fusion.face.lstm.weight_ih_l0" in state
    cfg = {"model": {"name": "paper2023"}, "head": {"name": "binary"},
           "fusion": {"name": "late", "params": {"face_hidden": 512, "pose_hidden": 64, "out": 128}},
           "input": {"_target_": "addressee.models.transform.InputTransform", "image_size": 32}}  # fmt: skip
    loaded = load_network(_saved(tmp_path / "old", cfg, state))
    assert loaded.title == "late fusion, binary head" and loaded.fusion.temporal.pose.lstm.hidden_size == 64
    faces, poses = torch.randn(2, 10, 3, 32, 32), torch.randn(2, 10, 1, 18, 3)
    with torch.no_grad():
        assert torch.equal(loaded(faces, poses), net(faces, poses))


def test_a_composed_run_of_an_earlier_version_loads_as_it_was(tmp_path):
    """Earlier versions saved a composed model's config with the unused 2023 `fusion` and `optim` beside it
    and its input transform under `addressee.models.augment`."""
    cfg = compose(["model=xae"])
    torch.manual_seed(0)
    net = build_network(cfg).eval()
    old = OmegaConf.to_container(cfg, resolve=True)
    old["fusion"] = {"name": "intermediate", "params": {"pose_repeat": 29, "hidden": 512, "out": 128}}
    old["input"]["_target_"] = "addressee.models.augment.FaceTransform50"
    loaded = load_network(_saved(tmp_path / "old", old, net.state_dict()))
    assert loaded.title == "xae model, three_class head" and "fusion" not in loaded.run.cfg
    faces, poses = torch.randn(2, 10, 3, 50, 50), torch.randn(2, 10, 1, 18, 3)
    with torch.no_grad():
        assert torch.equal(loaded(faces, poses), net(faces, poses))
