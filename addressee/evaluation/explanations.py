"""Explanations of a trained network's test decisions, as a table, a summary and figures (docs/explain.md).

`explain_network` attributes every test sequence of a fold (`attribution.attribute`: modality share,
frame and keypoint importance, face saliency) and writes into one folder, complete or absent:
- `explain.csv`: one row per test sequence (slot, utterance, position, label, prediction, correct,
  face_share, pose_share, ig_delta, frame_0…frame_9, kp_<joint>);
- `explain_summary.json`: means per true class and per correct/incorrect under `explain/...` keys;
- `modality.png`, `frames.png`, `keypoints.png`, `saliency.png`;
- for a model that explains itself (XAE's attention, `attention.py`): att_* columns in explain.csv, the
  attention's means, its agreement with the attributions and its randomisation check in the summary,
  `attention_modality.png`, `attention_frames.png`, `attention_maps.png` and `attention_maps.npy`
  (the ViT's class-token maps [N, T, 12, 12], float16).
Used by `python -m addressee.explain` and by training (`evaluation.explain=true`)."""

from __future__ import annotations

import json
import time
from functools import partial
from pathlib import Path

import matplotlib
import numpy as np
import pandas as pd
import torch
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from addressee.errors import AddresseeError
from addressee.evaluation import attention
from addressee.evaluation.attribution import Attributions, attribute
from addressee.files import atomic_dir
from addressee.models.loading import network_for
from addressee.paths import CONF_DIR
from addressee.perception.vision.keypoints import N_KEYPOINTS

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

JOINTS = ("nose", "neck", "r_shoulder", "r_elbow", "r_wrist", "l_shoulder", "l_elbow", "l_wrist", "r_hip",
          "r_knee", "r_ankle", "l_hip", "l_knee", "l_ankle", "r_eye", "l_eye", "r_ear", "l_ear")  # fmt: skip
#: What an explain folder may hold: anything else means it is not one, and it is not replaced.
OUTPUT_SUFFIXES = (".csv", ".json", ".png", ".npy")


def default_options(overrides: dict | None = None) -> DictConfig:
    """How decisions are attributed (conf/explain_options/default.yaml: `python -m addressee.explain`'s
    options and training's `evaluation.explain_args`), `overrides` merged over them: for callers that
    compose neither config (benchmarks)."""
    merged = OmegaConf.merge(OmegaConf.load(CONF_DIR / "explain_options" / "default.yaml"), overrides or {})
    assert isinstance(merged, DictConfig)  # a mapping merged over a mapping
    return merged


def explain_network(
    net, run_cfg: DictConfig, options: DictConfig, out: Path, name: str, log_to: tuple[str, str] | None = None
) -> dict:
    """Attribute the test sequences of `run_cfg`'s fold (with `options`: steps, batch_size, max_sequences,
    saliency_per_class — conf/explain_options — and, from `python -m addressee.explain`, fold and data
    overrides) and write them into `out`; `log_to` = (tracking URI, run id) also
    logs the folder as artifacts under explain/ and the summary's metrics to that run."""
    run_cfg = run_cfg.copy()
    OmegaConf.set_struct(run_cfg, False)
    if options.get("fold") is not None:
        run_cfg.fold = options.fold
    data = {k: v for k, v in (options.get("data") or {}).items() if v is not None}
    run_cfg.data = OmegaConf.merge(run_cfg.data, data)
    run_cfg.data.fold, run_cfg.data.num_workers = run_cfg.fold, 0
    out = Path(out)
    if out.exists() and any(p.suffix not in OUTPUT_SUFFIXES for p in out.iterdir()):
        raise AddresseeError(out, "exists and is not an earlier output of this command; choose another out=")
    datamodule = instantiate(run_cfg.data, _convert_="all", quiet=True)
    datamodule.setup("test")
    test = datamodule.sets["test"]
    n = len(test) if options.max_sequences is None else min(len(test), int(options.max_sequences))
    classes = net.classes
    start = time.perf_counter()
    parts = []
    with tqdm(total=n, unit="sequence", desc="explain") as bar:
        for i in range(0, n, options.batch_size):
            j = min(i + options.batch_size, n)
            parts.append(attribute(net, test.faces[i:j], test.poses[i:j], steps=options.steps))
            bar.update(j - i)
    table = attribution_table(parts, datamodule, test, n, classes)
    saliency_parts = [p.saliency for p in parts if p.saliency is not None]  # all or none: a face or not
    saliency = np.concatenate(saliency_parts) if saliency_parts else None
    own = attention.attend(net, test.faces[:n], test.poses[:n]) if hasattr(net, "explain") else None
    seconds = time.perf_counter() - start
    summary = summarise(table, classes, seconds, options.steps)
    if own:  # the model's own explanations (XAE's attention), beside the attributions
        for key, values in attention.columns(own).items():
            table[key] = values
        frames = table[[f"frame_{t}" for t in range(test.faces.shape[1])]].to_numpy()
        labels = table["label"].to_numpy()
        summary["metrics"].update(attention.summary(own, labels, classes))
        summary["metrics"].update(attention.agreement(own, frames, table["face_share"].to_numpy(), saliency))
        rebuild = partial(network_for, run_cfg)
        summary["metrics"].update(attention.randomisation(own, rebuild, test.faces[:n], test.poses[:n]))
    with atomic_dir(out) as tmp:
        table.to_csv(tmp / "explain.csv", index=False, float_format="%.6f")
        (tmp / "explain_summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        plot(table, classes, tmp, name)
        if saliency is not None:
            plot_saliency(saliency, test.faces[:n].numpy(), table, classes, int(options.saliency_per_class), tmp)
        if own:
            attention.plot(own, table["label"].to_numpy(), test.faces[:n].numpy(), classes, tmp, name)
            if own.face_maps is not None:
                np.save(tmp / "attention_maps.npy", own.face_maps.astype(np.float16))
    print(f"explained {n} test sequences of fold {run_cfg.fold} ({name}) in {seconds:.0f} s → {out}")
    for c in classes:
        key = f"explain/modality/face_share/{c}"
        if key in summary["metrics"]:
            print(f"  {c:<14} face share {summary['metrics'][key]:.3f}")
    if log_to is not None:
        log_to_mlflow(*log_to, out, summary["metrics"])
    return summary


def attribution_table(parts: list[Attributions], datamodule, test, n: int, classes: tuple[str, ...]) -> pd.DataFrame:
    """One row per attributed test sequence: where it is from, label and prediction, the summaries."""
    cat = {
        k: np.concatenate([getattr(p, k) for p in parts])
        for k in ("target", "face_share", "pose_share", "frames", "delta")
    }
    table = pd.DataFrame(
        {
            "slot": np.asarray(datamodule.store.slot_names)[test.info["slot"][:n].numpy()],
            "utterance": test.info["utterance"][:n].numpy(),
            "position": test.info["position"][:n].numpy(),
            "label": np.asarray(classes)[test.labels[:n].numpy()],
            "prediction": np.asarray(classes)[cat["target"]],
            "face_share": cat["face_share"],
            "pose_share": cat["pose_share"],
            "ig_delta": cat["delta"],
        }
    )
    table["correct"] = table["label"] == table["prediction"]
    for t in range(cat["frames"].shape[1]):
        table[f"frame_{t}"] = cat["frames"][:, t]
    if parts[0].keypoints is not None:
        keypoints = np.concatenate([p.keypoints for p in parts])
        for k, name in enumerate(JOINTS[:N_KEYPOINTS]):
            table[f"kp_{name}"] = keypoints[:, k]
    return table


def log_to_mlflow(uri: str, run_id: str, out: Path, metrics: dict[str, float]) -> None:
    """The outputs as artifacts under explain/ and the summary's metrics, on the trained model's run."""
    from mlflow import MlflowClient
    from mlflow.entities import Metric

    client = MlflowClient(uri)
    now = int(time.time() * 1000)
    client.log_batch(run_id, metrics=[Metric(k, float(v), now, 0) for k, v in metrics.items()])
    client.log_artifacts(run_id, str(out), artifact_path="explain")
    print(f"  logged to MLflow run {run_id} (artifacts under explain/, metrics explain/...)")


def summarise(table: pd.DataFrame, classes: tuple[str, ...], seconds: float, steps: int) -> dict:
    metrics = {"explain/modality/face_share": float(table["face_share"].mean())}
    groups = [("all", table["label"].notna())] + [(c, table["label"] == c) for c in classes]
    groups += [("correct", table["correct"]), ("incorrect", ~table["correct"])]
    for name, rows in groups:
        if rows.any():
            if name != "all":  # that one is explain/modality/face_share
                metrics[f"explain/modality/face_share/{name}"] = float(table.loc[rows, "face_share"].mean())
            frames = table.loc[rows, [c for c in table.columns if c.startswith("frame_")]].mean()
            metrics.update({f"explain/frames/{name}/{k}": float(v) for k, v in frames.items()})
    joints = [c for c in table.columns if c.startswith("kp_")]
    metrics.update({f"explain/keypoints/{c[3:]}": float(table[c].mean()) for c in joints})
    return {"sequences": len(table), "seconds": round(seconds, 2), "steps": steps, "metrics": metrics}


def _save(fig, ax, what: str, title: str, path: Path, ylabel: str) -> None:
    ax.set_ylabel(ylabel)
    ax.set_title(f"{what}\n{title}", fontsize=9)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot(table: pd.DataFrame, classes: tuple[str, ...], out: Path, title: str) -> None:
    frames = [c for c in table.columns if c.startswith("frame_")]
    fig, ax = plt.subplots(figsize=(5, 3.2))
    shares = [table.loc[table["label"] == c, "face_share"].mean() for c in classes]
    ax.bar(classes, shares, color="#4c72b0", label="face")
    ax.bar(classes, [1 - s for s in shares], bottom=shares, color="#dd8452", label="pose")
    _save(fig, ax, "modality share per true class", title, out / "modality.png", "share of |Shapley value|")
    fig, ax = plt.subplots(figsize=(5, 3.2))
    for c in classes:
        rows = table["label"] == c
        if rows.any():
            ax.plot(range(len(frames)), table.loc[rows, frames].mean(), marker="o", label=c)
    ax.set_xlabel("frame of the 0.8 s window")
    _save(fig, ax, "frame importance per true class", title, out / "frames.png", "share of |occlusion effect|")
    joints = [c for c in table.columns if c.startswith("kp_")]
    if joints:
        fig, ax = plt.subplots(figsize=(7, 3.2))
        ax.bar([j[3:] for j in joints], table[joints].mean(), color="#55a868")
        ax.tick_params(axis="x", rotation=70, labelsize=7)
        _save(fig, ax, "keypoint importance", title, out / "keypoints.png", "share of |occlusion effect|")


def plot_saliency(saliency, faces, table, classes, per_class: int, out: Path) -> None:
    """The middle frame's crop of `per_class` sequences per true class, saliency overlaid where it is at
    least a fifth of the map's peak."""
    picks = [(c, i) for c in classes for i in np.flatnonzero(table["label"].to_numpy() == c)[:per_class]]
    if not picks:
        return
    fig, axes = plt.subplots(1, len(picks), figsize=(1.8 * len(picks), 2.2), squeeze=False)
    for ax, (c, i) in zip(axes[0], picks, strict=True):
        t = saliency.shape[1] // 2
        face = faces[i, t]
        heat = saliency[i, t]
        heat = np.asarray(
            torch.nn.functional.interpolate(torch.from_numpy(heat)[None, None], size=face.shape[:2], mode="bilinear")[
                0, 0
            ]
        )
        ax.imshow(face)
        heat = heat / (heat.max() or 1.0)  # |integrated gradients|, the top 80 % of the range drawn
        ax.imshow(np.ma.masked_less(heat, 0.2), cmap="inferno", alpha=0.6, vmin=0, vmax=1)
        ax.set_title(f"{c}\npred {table['prediction'].iloc[i]}", fontsize=7)
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(out / "saliency.png", dpi=90)
    plt.close(fig)
