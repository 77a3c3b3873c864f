"""A composed model's own explanations (method §14) and how far they agree with the post-hoc ones.

XAE explains itself through three attention parts, read off the forward pass (`ComposedNet.explain`):
- modality weights: the face-versus-pose softmax, two weights per frame [N, T, 2];
- temporal weights α: the recurrent attention's softmax over the T frames [N, T], read as the part of
  the 0.8 s that decided — `start`, `middle` or `end`, the third of the window holding α's peak (T = 10:
  frames 0–3, 4–6, 7–9);
- face maps: the ViT's class-token attention over its 12 × 12 patches, last block, mean over heads
  [N, T, 12, 12].
A model without one of the parts has None there (IAE has none of them).

Agreement with the attributions of `attribution.attribute` (Spearman ρ per sequence, averaged): α
against the occlusion frame importance; the mean face weight against the Shapley face share (Pearson r
over sequences, and the mean absolute difference); the face map against integrated-gradients saliency
pooled to the same patches. Model randomisation (Adebayo et al., 2018) on the attention: ρ between the
trained network's attention and that of the same architecture re-initialised — an explanation that
follows the model drops well below 1.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from addressee.evaluation.sanity import RESEEDS, rank_correlation
from addressee.models.protocol import Network

PHASES = ("start", "middle", "end")


@dataclass
class Attention:
    """Per sequence (N of them): what each attention part weighed; None where the model lacks the part."""

    modality: np.ndarray | None  # [N, T, 2] (face, pose) weights, rows sum to 1
    frames: np.ndarray | None  # [N, T] α, rows sum to 1
    face_maps: np.ndarray | None  # [N, T, g, g] class-token attention over the ViT's patches

    def __bool__(self) -> bool:
        return any(x is not None for x in (self.modality, self.frames, self.face_maps))


def attend(net: Network, faces: torch.Tensor, poses: torch.Tensor, batch_size: int = 32) -> Attention:
    """Store-format sequences (uint8 faces [N, T, 50, 50, 3], poses [N, T, 18, 3]) → their attention."""
    transform = net.eval_transform()
    got: dict[str, list[np.ndarray]] = {"modality": [], "frames": [], "face_attention": []}
    with torch.inference_mode():
        for i in range(0, len(faces), batch_size):
            x = transform(faces[i : i + batch_size], poses[i : i + batch_size])
            out = net.explain(*x)
            for key in got:
                if out[key] is not None:
                    got[key].append(out[key].float().numpy())
    cat = {k: np.concatenate(v) if v else None for k, v in got.items()}
    maps = cat["face_attention"]
    if maps is not None:
        grid = int(round(maps.shape[-1] ** 0.5))
        maps = maps.reshape(*maps.shape[:2], grid, grid)
    return Attention(cat["modality"], cat["frames"], maps)


def phase(frames: np.ndarray) -> np.ndarray:
    """The third of the window (start, middle, end) that holds each row's peak α: [N] of names."""
    thirds = np.array_split(np.arange(frames.shape[1]), 3)
    which = np.zeros(frames.shape[1], dtype=int)
    for k, idx in enumerate(thirds):
        which[idx] = k
    return np.asarray(PHASES)[which[frames.argmax(axis=1)]]


def columns(att: Attention) -> dict[str, np.ndarray]:
    """explain.csv's attention columns: att_face_<t> (the face's weight per frame), att_face (their mean),
    att_alpha_<t>, att_phase."""
    out: dict[str, np.ndarray] = {}
    if att.modality is not None:
        out["att_face"] = att.modality[..., 0].mean(axis=1)
        out.update({f"att_face_{t}": att.modality[:, t, 0] for t in range(att.modality.shape[1])})
    if att.frames is not None:
        out.update({f"att_alpha_{t}": att.frames[:, t] for t in range(att.frames.shape[1])})
        out["att_phase"] = phase(att.frames)
    return out


def pooled_saliency(saliency: np.ndarray, grid: int) -> np.ndarray:
    """|IG| face saliency [N, T, S, S] summed over the ViT's patches → [N, T, grid, grid] (the pixels
    beyond grid · patch, which the ViT never sees, left out)."""
    n, t, s, _ = saliency.shape
    patch = s // grid
    cut = saliency[..., : grid * patch, : grid * patch]
    return cut.reshape(n, t, grid, patch, grid, patch).sum(axis=(3, 5))


def _mean(x: np.ndarray) -> float:
    return float(np.nanmean(x)) if np.isfinite(x).any() else float("nan")


def agreement(
    att: Attention, frame_importance: np.ndarray, face_share: np.ndarray, saliency: np.ndarray | None
) -> dict[str, float]:
    """How far the attention agrees with the attributions (module docstring); `explain/attention/agreement/…`."""
    metrics: dict[str, float] = {}
    key = "explain/attention/agreement"
    if att.frames is not None:
        metrics[f"{key}/frames_spearman"] = _mean(rank_correlation(att.frames, frame_importance))
    if att.modality is not None:
        face = att.modality[..., 0].mean(axis=1)
        if len(face) > 1 and face.std() > 0 and face_share.std() > 0:
            metrics[f"{key}/face_share_pearson"] = float(np.corrcoef(face, face_share)[0, 1])
        metrics[f"{key}/face_share_abs_difference"] = float(np.abs(face - face_share).mean())
    if att.face_maps is not None and saliency is not None:
        grid = att.face_maps.shape[-1]
        pooled = pooled_saliency(saliency, grid)
        metrics[f"{key}/face_maps_spearman"] = _mean(
            rank_correlation(att.face_maps.reshape(-1, grid * grid), pooled.reshape(-1, grid * grid))
        )
    return metrics


def randomisation(
    att: Attention,
    rebuild: Callable[[], Network],
    faces: torch.Tensor,
    poses: torch.Tensor,
    seeds: tuple[int, ...] = RESEEDS,
) -> dict[str, float]:
    """Model randomisation on the attention: ρ between `att` (the trained network's) and the attention of
    `rebuild()` — the same architecture, freshly initialised under each seed — averaged over the seeds."""
    sums: dict[str, list[float]] = {}
    for seed in seeds:
        torch.manual_seed(seed)
        random = attend(rebuild().eval(), faces, poses)
        pairs = {
            "frames": (att.frames, random.frames),
            "modality": (
                None if att.modality is None else att.modality[..., 0],
                None if random.modality is None else random.modality[..., 0],
            ),
            "face_maps": (
                None if att.face_maps is None else att.face_maps.reshape(-1, att.face_maps[0, 0].size),
                None if random.face_maps is None else random.face_maps.reshape(-1, random.face_maps[0, 0].size),
            ),
        }
        for name, (a, b) in pairs.items():
            if a is not None and b is not None:
                sums.setdefault(name, []).append(_mean(rank_correlation(a, b)))
    return {f"explain/attention/randomisation/{k}_spearman": float(np.mean(v)) for k, v in sums.items()}


def summary(att: Attention, labels: np.ndarray, classes: tuple[str, ...]) -> dict[str, float]:
    """Means of the attention: the face weight, α per frame, and the share of sequences per phase — over
    all sequences and per true class (`explain/attention/…`)."""
    metrics: dict[str, float] = {}
    groups = [("all", np.ones(len(labels), dtype=bool))] + [(c, labels == c) for c in classes]
    for name, rows in groups:
        if not rows.any():
            continue
        if att.modality is not None:
            metrics[f"explain/attention/face_weight/{name}"] = float(att.modality[rows, :, 0].mean())
        if att.frames is not None:
            alpha = att.frames[rows].mean(axis=0)
            metrics.update({f"explain/attention/alpha/{name}/frame_{t}": float(a) for t, a in enumerate(alpha)})
            phases = phase(att.frames[rows])
            metrics.update({f"explain/attention/phase/{name}/{p}": float((phases == p).mean()) for p in PHASES})
    return metrics


def plot(
    att: Attention, labels: np.ndarray, faces: np.ndarray, classes: tuple[str, ...], out: Path, title: str
) -> None:
    """attention_modality.png (the face's weight per frame), attention_frames.png (α per frame) — means per
    true class — and attention_maps.png (the middle frame's crop of two sequences per class, its ViT map
    overlaid)."""
    import matplotlib.pyplot as plt

    face = None if att.modality is None else att.modality[..., 0]
    series = [
        (
            "attention_modality.png",
            face,
            "face weight (face-versus-pose attention)",
            "weight of the face (pose: 1 − it)",
        ),
        ("attention_frames.png", att.frames, "temporal attention α", "α (sums to 1 over the frames)"),
    ]
    for name, values, what, ylabel in series:
        if values is None:
            continue
        fig, ax = plt.subplots(figsize=(5, 3.2))
        for c in classes:
            rows = labels == c
            if rows.any():
                ax.plot(range(values.shape[1]), values[rows].mean(axis=0), marker="o", label=c)
        ax.set_xlabel("frame of the 0.8 s window")
        ax.set_ylabel(ylabel)
        ax.set_title(f"{what}, mean per true class\n{title}", fontsize=9)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(out / name, dpi=90)
        plt.close(fig)
    if att.face_maps is None:
        return
    picks = [(c, i) for c in classes for i in np.flatnonzero(labels == c)[:2]]
    if not picks:
        return
    fig, axes = plt.subplots(1, len(picks), figsize=(1.8 * len(picks), 2.2), squeeze=False)
    for ax, (c, i) in zip(axes[0], picks, strict=True):
        t = att.face_maps.shape[1] // 2
        grid = att.face_maps.shape[-1]
        seen = grid * (faces.shape[2] // grid)  # the pixels the ViT's patches cover
        heat = torch.nn.functional.interpolate(
            torch.from_numpy(att.face_maps[i, t])[None, None].float(), size=(seen, seen)
        )
        ax.imshow(faces[i, t])
        ax.imshow(heat[0, 0].numpy(), cmap="inferno", alpha=0.55, extent=(-0.5, seen - 0.5, seen - 0.5, -0.5))
        ax.set_xlim(-0.5, faces.shape[3] - 0.5)
        ax.set_ylim(faces.shape[2] - 0.5, -0.5)
        ax.set_title(f"{c}", fontsize=7)
        ax.axis("off")
    fig.suptitle("ViT class-token attention, middle frame", fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "attention_maps.png", dpi=90)
    plt.close(fig)
