"""The explanations' sanity checks on trained networks (docs/explain.md, "Sanity checks"): a planted cue
moves the modality share to the informative modality, and re-initialised weights change the
attributions (model randomisation, Adebayo et al., 2018)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from addressee.data.store import SequenceStore
from addressee.evaluation.attribution import attribute

#: Model randomisation: a trained and a re-initialised network's attributions must rank the inputs
#: differently: Spearman's ρ, averaged over the sequences and over three re-initialisations, below these
#: (docs/explain.md, "Sanity checks", has the measured values and how these were set).
SALIENCY_RHO, KEYPOINT_RHO = 0.8, 0.8  # docs/explain.md#model-randomisation: set after measuring


@pytest.fixture(scope="module")
def planted_runs(tiny_store, tmp_path_factory):
    """Intermediate fusion trained briefly (20 epochs, 48-pixel faces) on two planted-cue corpora: only the
    pose informative, and only the face."""
    from addressee.config import compose
    from addressee.evaluation.sanity import PLANTED_TRAINING, planted_cue_store
    from addressee.training.run import train

    root = tmp_path_factory.mktemp("planted")
    runs = {}
    for informative in ("pose", "face"):
        store = planted_cue_store(tiny_store, root / f"{informative}_store", informative)
        run = root / f"{informative}_run"
        scores = train(compose(["data=store", f"data.path={store}", *PLANTED_TRAINING, f"output_dir={run}"]))
        runs[informative] = (store, run, scores["test/sequence/f1_weighted"])
    return runs


def _explain(run, store, out):
    from addressee.config import compose
    from addressee.explain import explain

    cfg = compose([f"run={run}", "data.source=store", f"data.path={store}", "data.val_per_class=3",
                                  "steps=8", f"out={out}", "log=false"], "explain")  # fmt: skip
    explain(cfg)
    import pandas as pd

    return pd.read_csv(out / "explain.csv")


@pytest.mark.slow
@pytest.mark.parametrize("informative", ["pose", "face"])
def test_planted_cue_moves_the_modality_share(planted_runs, informative, tmp_path):
    """Faces shuffled across classes (the pose informative): the pose's share is clearly the larger one;
    poses shuffled (the face informative): the face's is."""
    store, run, f1 = planted_runs[informative]
    assert f1 > 0.6  # the model learned the planted cue, so there is something to explain
    table = _explain(run, store, tmp_path / "explain")
    share = table[f"{informative}_share"].mean()
    other = table[f"{'face' if informative == 'pose' else 'pose'}_share"].mean()
    assert share > 0.75 and share > 3 * other, (share, other)


def _attributions(run, store, seed=None, gradients=True):
    from addressee.models import build_model
    from addressee.models.loading import load_network

    net = load_network(run)
    if seed is not None:  # the same architecture, re-initialised
        torch.manual_seed(seed)
        net = build_model(net.name, net.head_name, image_size=48).eval()
    faces, poses = SequenceStore(store).take(np.arange(0, 72, 3))
    faces, poses = torch.from_numpy(faces), torch.from_numpy(poses)
    return attribute(net, faces, poses, steps=8, gradients=gradients), poses


@pytest.mark.slow
def test_randomised_weights_change_the_explanations(planted_runs):
    """Model randomisation (Adebayo et al., 2018): face saliency (face-informative model) and keypoint
    importance (pose-informative model) of the trained network rank their inputs differently from the same
    architecture's with fresh weights; a model explains like itself (ρ = 1). The planted wrists hold more
    of the trained model's keypoint importance than of a fresh one's (over 1.5 times)."""
    from addressee.evaluation.sanity import RESEEDS, rank_correlation

    store, run, _ = planted_runs["face"]
    trained, _ = _attributions(run, store)
    assert np.allclose(rank_correlation(trained.saliency, trained.saliency), 1.0)
    saliency_rho = [
        np.nanmean(rank_correlation(trained.saliency, _attributions(run, store, s)[0].saliency)) for s in RESEEDS
    ]
    store, run, _ = planted_runs["pose"]
    trained, poses = _attributions(run, store, gradients=False)  # keypoints: no Integrated Gradients needed
    detected = (poses[..., 2] > 0).any(1).numpy()  # never-detected joints have no importance in either
    fresh = [_attributions(run, store, s, gradients=False)[0].keypoints for s in RESEEDS]
    keypoint_rho = [np.nanmean(rank_correlation(trained.keypoints, k, detected)) for k in fresh]
    print(f"saliency ρ {np.round(saliency_rho, 3)}, keypoint ρ {np.round(keypoint_rho, 3)}")
    assert np.mean(saliency_rho) < SALIENCY_RHO and np.mean(keypoint_rho) < KEYPOINT_RHO, (saliency_rho, keypoint_rho)
    wrists, fresh_wrists = (
        trained.keypoints[:, [4, 7]].sum(1).mean(),
        np.mean([k[:, [4, 7]].sum(1).mean() for k in fresh]),
    )
    print(f"wrists: trained {wrists:.3f}, fresh {fresh_wrists:.3f}")
    assert wrists > 1.5 * fresh_wrists, (wrists, fresh_wrists)
