"""Which inputs decided: integrated gradients (Captum) over a sequence's face crops and poses.

    faces uint8 [B, T, 50, 50, 3], poses [B, T, 18, 3] ─ InputTransform (eval) ─ network inputs
        ─ IntegratedGradients(target = the predicted class) ─ attributions, same shapes as the inputs

Integrated gradients attribute the difference between the model's output (the predicted class's
log-probability) at the input and at a baseline, path-integrated from the baseline to the input; the
attributions sum to that difference up to the integration error Captum reports (`delta`). Baselines:
a zero face (the normalised mean image: no face information) and a zero pose (every keypoint
undetected, as OpenPose writes a missed one).

The summaries use absolute attributions: a feature that argues against the decision still decided it.
- modality share: the face's and the pose's summed |attribution| over their total (a model without one
  of them has a share of 1 for the other);
- frame importance: each of the T frames' summed |attribution| (both modalities) over the total;
- keypoint importance: each COCO-18 joint's |attribution| summed over x, y, confidence and frames,
  over the pose's total;
- face saliency: |attribution| summed over colour channels, per frame [T, S, S].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from captum.attr import IntegratedGradients

from addressee.models.network import AddresseeNet
from addressee.models.transform import InputTransform


@dataclass
class Attributions:
    """Per sequence (B of them): the predicted class, the summaries, and IG's convergence delta."""

    target: np.ndarray  # [B] predicted class index
    face_share: np.ndarray  # [B]
    pose_share: np.ndarray  # [B]
    frames: np.ndarray  # [B, T], rows sum to 1
    keypoints: np.ndarray | None  # [B, 18], rows sum to 1 (None without a pose encoder)
    saliency: np.ndarray | None  # [B, T, S, S] (None without a face encoder)
    delta: np.ndarray  # [B] sum of attributions − (f(input) − f(baseline))
    output_difference: np.ndarray  # [B] f(input) − f(baseline), the predicted class's log-probability


def _share(part: torch.Tensor, total: torch.Tensor) -> torch.Tensor:
    return torch.where(total > 0, part / total.clamp_min(torch.finfo(total.dtype).tiny), torch.zeros_like(part))


def attribute(
    net: AddresseeNet, faces: torch.Tensor, poses: torch.Tensor, steps: int = 32, internal_batch_size: int | None = None
) -> Attributions:
    """Integrated gradients of each sequence's predicted class, in store format (SPEC §13's inputs)."""
    net = net.eval()
    transform = InputTransform.for_network(net).eval()
    with torch.no_grad():
        face_in, pose_in = transform(faces, poses)
    uses_face, uses_pose = net.face_encoder is not None, net.pose_encoder is not None
    inputs = tuple(x for x, used in ((face_in, uses_face), (pose_in, uses_pose)) if used)

    def forward(*xs: torch.Tensor) -> torch.Tensor:
        it = iter(xs)
        face = next(it) if uses_face else None
        pose = next(it) if uses_pose else None
        return net(face, pose)

    with torch.no_grad():
        target = forward(*inputs).argmax(dim=1)
        baselines = tuple(torch.zeros_like(x) for x in inputs)
        difference = (
            forward(*inputs).gather(1, target[:, None])[:, 0] - forward(*baselines).gather(1, target[:, None])[:, 0]
        )
    ig = IntegratedGradients(forward)
    attributions, delta = ig.attribute(
        inputs,
        baselines=baselines,
        target=target,
        n_steps=steps,
        internal_batch_size=internal_batch_size,
        return_convergence_delta=True,
    )
    it = iter(attributions)
    face_attr = next(it).detach().abs() if uses_face else None  # [B, T, 3, S, S]
    pose_attr = next(it).detach().abs() if uses_pose else None  # [B, T, 1, 18, 3]
    b, t = faces.shape[:2]
    zero = torch.zeros(b, t)
    face_frames = face_attr.flatten(2).sum(2) if uses_face else zero
    pose_frames = pose_attr.flatten(2).sum(2) if uses_pose else zero
    face_total, pose_total = face_frames.sum(1), pose_frames.sum(1)
    total = face_total + pose_total
    frames = face_frames + pose_frames
    keypoints = None
    if uses_pose:
        joints = pose_attr[:, :, 0].sum(dim=(1, 3))  # [B, 18]
        keypoints = _share(joints, joints.sum(1, keepdim=True)).numpy()
    return Attributions(
        target=target.numpy(),
        face_share=_share(face_total, total).numpy(),
        pose_share=_share(pose_total, total).numpy(),
        frames=_share(frames, frames.sum(1, keepdim=True)).numpy(),
        keypoints=keypoints,
        saliency=face_attr.sum(2).numpy() if uses_face else None,
        delta=delta.detach().numpy(),
        output_difference=difference.numpy(),
    )
