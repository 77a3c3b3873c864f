"""What a run reports: its description in the MLflow UI, its params (method §10's first, then every
resolved config key), its artifacts and timing logged at the end, and the results table it prints."""

from __future__ import annotations

from pathlib import Path
from typing import Any, cast

from omegaconf import DictConfig, OmegaConf

from addressee.evaluation.keys import BUCKET_NAMES, bucket_key, class_key, level_key
from addressee.models.assembly import describe_model, model_name


def describe(cfg: DictConfig) -> str:
    """The run's description in the MLflow UI."""
    sweep = f", sweep {cfg.sweep.name}" if cfg.sweep.name else ""
    return (
        f"{describe_model(cfg)}, fold {cfg.fold} (slot {cfg.fold} held out), "
        f"data {cfg.data.name}, seed {cfg.seed}{sweep}. Scores: test/sequence|utterance|first/f1_weighted."
    )


def flatten(config: dict, prefix: str = "") -> dict[str, object]:
    out: dict[str, object] = {}
    for key, value in config.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten(value, f"{name}."))
        else:
            out[name] = value
    return out


def run_params(cfg: DictConfig, n_params: int, commit: str) -> dict[str, object]:
    """method §10 params first (model, fusion, head, fold, seed, data, n_params), then every resolved config
    key. A composed model has no fusion strategy: its `fusion` param is its model name, as in its tags."""
    params = {
        "model": str(cfg.model.name),
        "fusion": model_name(cfg),
        "head": cfg.head.name,
        "fold": cfg.fold,
        "seed": cfg.seed,
        "data": cfg.data.name,
        "n_params": n_params,
        "git_commit": commit,
    }
    resolved = flatten(cast(dict[str, Any], OmegaConf.to_container(cfg, resolve=True)))
    params.update({k: v for k, v in resolved.items() if k not in params})
    return params


def log_results(logger, artifacts: list[Path], seconds: float) -> None:
    run_id = logger.run_id
    for path in artifacts:
        logger.attempt(path.name, lambda path=path: logger.experiment.log_artifact(run_id, str(path)))
    size = sum(p.stat().st_size for p in artifacts)
    logger.log_metrics({"artifacts/bytes": float(size), "time/seconds": seconds})
    logger.attempt("a tag", lambda: logger.experiment.set_tag(run_id, "artifacts_bytes", str(size)))
    logger.finalize("success")


def print_results(cfg: DictConfig, scores: dict[str, float], classes: tuple[str, ...], out: Path, link: str) -> None:
    """The run's scores as a table; `link`: the MLflow UI's address of its runs table ("" when not logged)."""
    print()
    print(
        f"results — {describe_model(cfg)}, fold {cfg.fold}, data {cfg.data.name} "
        f"({scores['epochs']:.0f} epochs, {scores['seconds']:.0f} s)"
    )
    print(f"  {'weighted F1':<24}{'sequences':>10}{'utterances':>12}{'first seq.':>12}")
    levels = [scores[level_key(level)] for level in ("sequence", "utterance", "first")]
    print(f"  {'':<24}{levels[0]:>10.3f}{levels[1]:>12.3f}{levels[2]:>12.3f}")
    print(f"  {'per class (sequences)':<24}{'precision':>10}{'recall':>12}{'F1':>12}")
    for name in classes:
        p, r, f = (scores[class_key(name, m)] for m in ("precision", "recall", "f1"))
        print(f"  {name:<24}{p:>10.3f}{r:>12.3f}{f:>12.3f}")
    buckets = [f"{b} {scores[bucket_key(b)]:.3f}" for b in BUCKET_NAMES if bucket_key(b) in scores]
    print(f"  incremental weighted F1: {', '.join(buckets)}")
    print(f"  artifacts: {out}")
    if link:
        print(f"  open the MLflow UI:  make ui   (then {link})")
