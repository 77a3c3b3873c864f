"""Which inputs decided: Captum attributions of a sequence's prediction to its face crops and poses.

    faces uint8 [B, T, 50, 50, 3], poses [B, T, 18, 3] ─ the input transform (eval) ─ network inputs
        ─ attributions of the predicted class's log-probability f, against one baseline per modality

Baselines: a zero face (the normalised mean image: no face information) and a zero pose (every
keypoint undetected, as OpenPose writes a missed one). Each question is answered at its own grain,
with the method that passed the sanity checks at that grain (docs/explain.md):

- modality share: the exact two-player Shapley values of {face, pose} (`ShapleyValues`, one feature
  group per modality: 4 forward passes). φ_face = ½[(f(x_f, x_p) − f(b_f, x_p)) + (f(x_f, b_p) −
  f(b_f, b_p))]; the share is |φ_face| / (|φ_face| + |φ_pose|). A model without one modality has a
  share of 1 for the other. Summed pixel attributions would instead favour the face for its size
  (76,800 input values a frame against the pose's 54);
- frame importance: occlusion (`FeatureAblation`): frame t's face and pose both set to their
  baselines, |f(x) − f(x without frame t)|, as shares of the T frames' total;
- keypoint importance: occlusion of one COCO-18 joint (x, y, confidence, in every frame) to
  undetected, as shares of the 18 joints' total. Integrated gradients summed per joint were tried
  first and failed the model-randomisation check: they ranked the joints almost as a re-initialised
  network's did (Spearman 0.86), i.e. by the coordinates' magnitude rather than by the model;
- face saliency: integrated gradients (`IntegratedGradients`) on the face pixels, |attribution|
  summed over colour channels, per frame [T, S, S]. IG's attributions over both inputs sum to
  f(x) − f(baseline) up to the integration error Captum reports (`delta`): completeness.

The encoders see one frame at a time, so an occlusion that swaps whole frames or a whole modality
for its baseline swaps their per-frame embeddings: the modality shares and the frame importance are
computed on the embeddings (each encoder runs twice, on the input and on its baseline, instead of
once per perturbation), and the keypoint importance re-runs only the pose encoder. The result is the
same function of the network; only the face encoder's repeated passes are saved.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from captum.attr import FeatureAblation, IntegratedGradients, ShapleyValues
from torch import nn

from addressee.models.protocol import Network


@dataclass
class Attributions:
    """Per sequence (B of them): the predicted class, the summaries, and IG's convergence delta."""

    target: np.ndarray  # [B] predicted class index
    face_share: np.ndarray  # [B] |φ_face| / (|φ_face| + |φ_pose|)
    pose_share: np.ndarray  # [B] 1 − face_share
    frames: np.ndarray  # [B, T], rows sum to 1 (all zero where no frame changes the output)
    keypoints: np.ndarray | None  # [B, 18], rows sum to 1 (None without a pose encoder)
    saliency: np.ndarray | None  # [B, T, S, S] (None without a face encoder)
    delta: np.ndarray  # [B] Σ IG attributions − (f(input) − f(baseline))
    output_difference: np.ndarray  # [B] f(input) − f(baseline)


def _share(part: torch.Tensor, total: torch.Tensor) -> torch.Tensor:
    return torch.where(total > 0, part / total.clamp_min(torch.finfo(total.dtype).tiny), torch.zeros_like(part))


def _group_mask(x: torch.Tensor, axis: int, n: int) -> torch.Tensor:
    """A feature mask broadcastable to `x` (batch dim 1) whose value is the index along `axis`."""
    shape = [1] * x.dim()
    shape[axis] = n
    return torch.arange(n).view(shape).expand(1, *x.shape[1:])


def _per_group(attribution: torch.Tensor, axis: int) -> torch.Tensor:
    """Ablation attributions repeat a group's value over its elements: take one element per group."""
    index = [slice(None)] + [0] * (attribution.dim() - 1)
    index[axis] = slice(None)
    return attribution[tuple(index)]


def _per_frame(encoder: nn.Module, x: torch.Tensor) -> torch.Tensor:
    """[B, T, …] → [B, T, features]: a per-frame encoder over every frame (as the network's forward)."""
    return encoder(x.flatten(0, 1)).view(*x.shape[:2], -1)


def _modality_shares(
    classify: Callable[..., torch.Tensor], embedded: tuple[torch.Tensor, ...], baselines: tuple, target: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """The face's and the pose's share of each decision: exact two-player Shapley values, one feature group
    per modality, on the frame embeddings (a sequence with no attribution at all gives both 0)."""
    face, pose = embedded
    modality = ShapleyValues(classify).attribute(
        embedded, baselines=baselines, target=target,
        feature_mask=(torch.zeros(1, *face.shape[1:], dtype=torch.long),
                      torch.ones(1, *pose.shape[1:], dtype=torch.long)),
    )  # fmt: skip
    phi = torch.stack([m.flatten(1)[:, 0] for m in modality], 1).abs()  # [B, 2]
    face_share = _share(phi[:, 0], phi.sum(1))
    return face_share, torch.where(phi.sum(1) > 0, 1 - face_share, 0.0)


def _joint_shares(
    classify: Callable[..., torch.Tensor], embedded: tuple[torch.Tensor, ...], pose_encoder: nn.Module,
    pose_in: torch.Tensor, target: torch.Tensor,
):  # fmt: skip
    """Each of the 18 joints' share, by occluding it in all 10 frames: only the pose encoder runs again
    (the pose is the last input)."""

    def pose_only(p: torch.Tensor) -> torch.Tensor:
        return classify(*embedded[:-1], _per_frame(pose_encoder, p))

    joint_ablation = FeatureAblation(pose_only).attribute(
        pose_in, baselines=0.0, target=target, feature_mask=_group_mask(pose_in, 3, pose_in.shape[3])
    )
    joints = _per_group(joint_ablation, 3).abs()  # [B, 18]
    return _share(joints, joints.sum(1, keepdim=True)).numpy()


def attribute(
    net: Network,
    faces: torch.Tensor,
    poses: torch.Tensor,
    steps: int = 32,
    internal_batch_size: int | None = None,
    gradients: bool = True,
) -> Attributions:
    """Attributions of each sequence's predicted class, inputs in store format (method §13's inputs).
    `gradients=False` leaves out Integrated Gradients, the costly part (saliency None, delta NaN), for a
    caller that needs only the shares, frames and keypoints."""
    net = net.eval()
    transform = net.eval_transform()
    with torch.no_grad():
        face_in, pose_in = transform(faces, poses)
    uses = (net.face_encoder is not None, net.pose_encoder is not None)
    inputs = tuple(x for x, used in zip((face_in, pose_in), uses, strict=True) if used)
    baselines = tuple(torch.zeros_like(x) for x in inputs)

    def forward(*xs: torch.Tensor) -> torch.Tensor:
        it = iter(xs)
        face = next(it) if uses[0] else None
        pose = next(it) if uses[1] else None
        return net(face, pose)

    encoders = tuple(e for e in (net.face_encoder, net.pose_encoder) if e is not None)

    def classify(*embedded: torch.Tensor) -> torch.Tensor:  # per-frame embeddings → log-probabilities
        it = iter(embedded)
        return net.head(net.fusion(next(it) if uses[0] else None, next(it) if uses[1] else None))

    b, t = faces.shape[:2]
    with torch.no_grad():
        embedded = tuple(_per_frame(e, x) for e, x in zip(encoders, inputs, strict=True))
        # every frame's baseline is the same input, so its embedding is computed once and repeated
        embedded_baselines = tuple(
            _per_frame(e, x[:1, :1]).expand(b, t, -1).contiguous() for e, x in zip(encoders, baselines, strict=True)
        )
        output = classify(*embedded)
        target = output.argmax(dim=1)
        difference = (output - classify(*embedded_baselines)).gather(1, target[:, None])[:, 0]
        if all(uses):
            face_share, pose_share = _modality_shares(classify, embedded, embedded_baselines, target)
        else:
            face_share = torch.full((b,), 1.0 if uses[0] else 0.0)
            pose_share = 1 - face_share
        frame_ablation = FeatureAblation(classify).attribute(
            embedded, baselines=embedded_baselines, target=target,
            feature_mask=tuple(_group_mask(x, 1, t) for x in embedded),
        )  # fmt: skip
        frames = _per_group(frame_ablation[0], 1).abs()  # [B, T]
        keypoints = (
            _joint_shares(classify, embedded, net.pose_encoder, inputs[-1], target)
            if net.pose_encoder is not None
            else None
        )

    saliency, delta = None, torch.full((b,), float("nan"))
    if gradients:
        ig = IntegratedGradients(forward)
        integrated, delta = ig.attribute(
            inputs,
            baselines=baselines,
            target=target,
            n_steps=steps,
            internal_batch_size=internal_batch_size,
            return_convergence_delta=True,
        )
        saliency = integrated[0].detach().abs().sum(2).numpy() if uses[0] else None  # [B, T, S, S]
    return Attributions(
        target=target.numpy(),
        face_share=face_share.numpy(),
        pose_share=pose_share.numpy(),
        frames=_share(frames, frames.sum(1, keepdim=True)).numpy(),
        keypoints=keypoints,
        saliency=saliency,
        delta=delta.detach().numpy(),
        output_difference=difference.numpy(),
    )
