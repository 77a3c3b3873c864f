"""A composed model's own explanations (addressee/evaluation/attention.py, docs/explain.md): the phase
reading, the pooling of saliency to the ViT's patches, the agreement and randomisation figures, the
explain command's outputs for XAE, and the planted-cue check on the attention of a trained XAE."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import torch

from addressee.evaluation import attention
from addressee.evaluation.attention import Attention

#: A small XAE (ViT of 2 blocks, 12 wide) with constant learning rates, trained briefly on the tests' tiny
#: corpus: XAE's own parts at a size that learns in about a minute on 2 CPU cores.
SMALL_XAE = (
    "model=xae", "model.face.embed_dim=12", "model.face.depth=2", "model.face.num_classes=24",
    "model.pose.out_features=24", "model.pose.hidden=24", "model.optimizers.face.optimizer.lr=1e-3",
    "model.optimizers.temporal.optimizer.lr=1e-3", "model.optimizers.face.scheduler.gamma=1.0",
    "model.optimizers.merge.scheduler.gamma=1.0", "model.optimizers.temporal.scheduler.gamma=1.0",
    "trainer.max_epochs=12", "data.val_per_class=3", "logger=none", "trainer.enable_progress_bar=false",
)  # fmt: skip


def test_the_phase_is_the_third_that_holds_the_peak():
    frames = np.zeros((4, 10))
    for row, peak in enumerate((0, 3, 5, 9)):
        frames[row, peak] = 1.0
    assert list(attention.phase(frames)) == ["start", "start", "middle", "end"]


def test_saliency_is_pooled_over_the_patches_the_vit_sees():
    saliency = np.zeros((1, 1, 50, 50))
    saliency[0, 0, 4:8, 8:12] = 1.0  # patch (1, 2)
    saliency[0, 0, 49, 49] = 5.0  # a pixel no patch covers
    pooled = attention.pooled_saliency(saliency, 12)
    assert pooled.shape == (1, 1, 12, 12) and pooled[0, 0, 1, 2] == 16.0 and pooled.sum() == 16.0


def test_agreement_is_one_when_the_attention_is_the_attribution():
    rng = np.random.default_rng(0)
    frames = rng.dirichlet(np.ones(10), size=6)
    face = rng.uniform(0.2, 0.8, size=(6, 10))
    att = Attention(np.stack([face, 1 - face], axis=-1), frames, None)
    same = attention.agreement(att, frames, face.mean(axis=1), None)
    assert same["explain/attention/agreement/frames_spearman"] == pytest.approx(1.0)
    assert same["explain/attention/agreement/face_share_pearson"] == pytest.approx(1.0)
    assert same["explain/attention/agreement/face_share_abs_difference"] == pytest.approx(0.0)
    reversed_frames = attention.agreement(att, frames[:, ::-1], 1 - face.mean(axis=1), None)
    assert reversed_frames["explain/attention/agreement/face_share_pearson"] == pytest.approx(-1.0)
    assert reversed_frames["explain/attention/agreement/frames_spearman"] < 0.5


@pytest.mark.slow
def test_explain_writes_the_attention_of_xae(tiny_store, tmp_path):
    from addressee.config import compose
    from addressee.explain import explain
    from addressee.models.loading import untrained_run

    run = untrained_run(tmp_path / "run", model="xae")
    cfg = compose([f"run={run}", "data.source=store", f"data.path={tiny_store}", "data.val_per_class=3",
                   "steps=2", "max_sequences=5", f"out={tmp_path / 'x'}", "log=false"], "explain")  # fmt: skip
    metrics = explain(cfg)["metrics"]
    table = pd.read_csv(tmp_path / "x" / "explain.csv")
    alpha = table[[f"att_alpha_{t}" for t in range(10)]].to_numpy()
    np.testing.assert_allclose(alpha.sum(axis=1), 1.0, atol=1e-5)
    assert set(table["att_phase"]) <= {"start", "middle", "end"} and table["att_face"].between(0, 1).all()
    maps = np.load(tmp_path / "x" / "attention_maps.npy")
    assert maps.shape == (5, 10, 12, 12)
    for name in ("attention_modality.png", "attention_frames.png", "attention_maps.png"):
        assert (tmp_path / "x" / name).stat().st_size > 1000
    keys = ["agreement/frames_spearman", "agreement/face_maps_spearman", "randomisation/frames_spearman"]
    assert all(np.isfinite(metrics[f"explain/attention/{k}"]) for k in keys)
    summary = json.loads((tmp_path / "x" / "explain_summary.json").read_text())
    assert summary["metrics"]["explain/attention/face_weight/all"] == pytest.approx(table["att_face"].mean(), abs=1e-5)


@pytest.mark.slow
def test_the_attention_follows_a_planted_pose_cue(tiny_store, tmp_path):
    """Faces shuffled across classes and a raised-hand pose cue planted (sanity.planted_cue_store): XAE
    learns the cue, and its face-versus-pose attention gives the pose the larger weight; its temporal
    attention is the trained model's, not the architecture's (randomisation ρ well below 1)."""
    from addressee.config import compose
    from addressee.data.store import SequenceStore
    from addressee.evaluation.sanity import planted_cue_store
    from addressee.models.loading import load_network, network_for
    from addressee.training.run import train

    store = planted_cue_store(tiny_store, tmp_path / "store", "pose")
    out = tmp_path / "run"
    scores = train(compose(["data=store", f"data.path={store}", *SMALL_XAE, f"output_dir={out}"]))
    assert scores["test/sequence/f1_weighted"] > 0.8  # the cue was learned: there is something to explain
    net = load_network(out)
    faces, poses = SequenceStore(store).take(np.arange(40))
    faces, poses = torch.from_numpy(np.asarray(faces)), torch.from_numpy(np.asarray(poses))
    own = attention.attend(net, faces, poses)
    assert own.modality is not None and own.modality[..., 0].mean() < 0.4  # the pose outweighs the face
    assert net.run is not None
    random = attention.randomisation(own, lambda: network_for(net.run.cfg), faces, poses)
    assert random["explain/attention/randomisation/modality_spearman"] < 0.5
