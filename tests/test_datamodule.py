from __future__ import annotations

import pytest
import torch
from launcher import run_python

from addressee.config import compose
from addressee.training.build import build_datamodule, build_module


@pytest.mark.parametrize(("labeling", "classes"), [("three_class", 3), ("binary", 2)])
def test_batches_reach_the_model_in_shape(tiny_data_overrides, labeling, classes):
    cfg = compose([*tiny_data_overrides, f"data.labeling={labeling}", "fold=1"])
    dm = build_datamodule(cfg)
    dm.setup("fit")
    transform = build_module(cfg).transform  # the model's input transform (method §5)
    raw = next(iter(dm.train_dataloader()))
    assert raw["faces"].dtype == torch.uint8 and raw["faces"].shape == (10, 10, 50, 50, 3)
    assert raw["poses"].shape == (10, 10, 18, 3)
    assert raw["label"].shape == (10,) and raw["label"].dtype == torch.int64
    for key in ("slot", "speaker", "utterance", "position"):
        assert raw[key].shape == (10,)
    for train in (True, False):
        faces, poses = transform.train(train)(raw["faces"], raw["poses"])
        assert faces.shape == (10, 10, 3, 160, 160) and faces.dtype == torch.float32
        assert poses.shape == (10, 10, 1, 18, 3) and poses.dtype == torch.float32
    test = next(iter(dm.test_dataloader()))
    assert (test["slot"] == 1).all()
    labels = torch.cat([b["label"] for b in dm.train_dataloader()])
    assert set(labels.tolist()) == set(range(classes))
    assert dm.classes == (("ROBOT", "LEFT", "RIGHT") if classes == 3 else ("ADDRESSED", "NOT_ADDRESSED"))


def test_eval_transform_does_not_shift_poses(tiny_data_overrides):
    cfg = compose(tiny_data_overrides)
    dm, transform = build_datamodule(cfg), build_module(cfg).transform
    dm.setup()
    raw = next(iter(dm.val_dataloader()))
    assert torch.equal(transform.eval()(raw["faces"], raw["poses"])[1][:, :, 0], raw["poses"])
    assert not torch.equal(transform.train()(raw["faces"], raw["poses"])[1][:, :, 0], raw["poses"])


def test_pose_only_model_transforms_no_faces(tiny_data_overrides):
    cfg = compose([*tiny_data_overrides, "fusion=pose"])
    dm, transform = build_datamodule(cfg), build_module(cfg).transform
    dm.setup()
    raw = next(iter(dm.val_dataloader()))
    faces, poses = transform.eval()(raw["faces"], raw["poses"])
    assert faces is None and poses.shape == (len(raw["label"]), 10, 1, 18, 3)


def test_same_seed_same_order(tiny_data_overrides):
    def first_labels(seed):
        dm = build_datamodule(compose([*tiny_data_overrides, f"seed={seed}"]))
        dm.setup()
        return torch.cat([b["utterance"] for b in dm.train_dataloader()])

    assert torch.equal(first_labels(0), first_labels(0))
    assert not torch.equal(first_labels(0), first_labels(1))


@pytest.mark.slow
def test_summary_last_line(tiny_store):
    result = run_python("-m", "addressee.data", "summary", "data=store", f"data.path={tiny_store}", check=True)
    last = result.stdout.strip().splitlines()[-1].split()
    assert last[0] == "sequences" and last[2::2] == ["ROBOT", "LEFT", "RIGHT", "GROUP"]
    assert int(last[1]) == sum(int(v) for v in last[3::2])
    assert "missing keypoints" in result.stdout and "slot02" in result.stdout
