"""One training run, end to end: what `python train.py` does with its composed config.

datamodule → LightningModule → Trainer (callbacks, logger) → fit → test → scores, artifacts, a results
table. Every piece is built from its config group (`build`); nothing is hidden.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import lightning as L
import torch
from omegaconf import DictConfig, OmegaConf

from addressee import tracking
from addressee.errors import AddresseeError, writing
from addressee.evaluation.keys import BUCKET_NAMES, bucket_key, class_key, level_key
from addressee.models.module import VAL_LOSS
from addressee.tracking import check_server, git_commit, opening_store, resolve_uri
from addressee.training.build import (
    build_callbacks,
    build_datamodule,
    build_logger,
    build_module,
    build_trainer,
    is_mlflow,
    is_primary,
    tested_weights,
)
from addressee.training.checks import check_config, check_resume
from addressee.training.journal import write_run_record
from addressee.training.sweeps import sweep_membership


def flatten(config: dict, prefix: str = "") -> dict[str, object]:
    out: dict[str, object] = {}
    for key, value in config.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten(value, f"{name}."))
        else:
            out[name] = value
    return out


def output_dir(cfg: DictConfig) -> Path:
    if cfg.get("output_dir"):
        return Path(cfg.output_dir)
    from hydra.core.hydra_config import HydraConfig

    return Path(HydraConfig.get().runtime.output_dir)


def train(cfg: DictConfig) -> dict[str, float]:
    """Train and test one (fusion, head, fold); returns the test scores plus `val/loss`.

    In a named sweep (`sweep.name`), a config that already FINISHED under the sweep's parent run is not
    trained again: its logged metrics are returned. A run that raises is marked FAILED in MLflow."""
    check_config(cfg)
    with restored_environment("MLFLOW_TRACKING_URI", *HTTP_RETRIES):  # Lightning's logger sets the URI
        for name, value in HTTP_RETRIES.items():
            os.environ.setdefault(name, value)
        return _logged(cfg)


#: How long an MLflow call waits for a server that went away before the run goes on off-line (unless set
#: in the environment): 3 retries 1, 2 and 4 s apart, 20 s per request — not MLflow's 7 retries over 255 s.
HTTP_RETRIES = {
    "MLFLOW_HTTP_REQUEST_MAX_RETRIES": "3",
    "MLFLOW_HTTP_REQUEST_BACKOFF_FACTOR": "1",
    "MLFLOW_HTTP_REQUEST_TIMEOUT": "20",
}


@contextmanager
def restored_environment(*names: str) -> Iterator[None]:
    before = {name: os.environ.get(name) for name in names}
    try:
        yield
    finally:
        for name, value in before.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def _logged(cfg: DictConfig) -> dict[str, float]:
    """`train` with its MLflow run: created first, marked FAILED or KILLED if the run does not finish."""
    if not is_primary():  # a DDP worker trains and tests its share; rank 0 logs, writes and prints
        return _train(cfg, False, "", primary=False)
    uri = resolve_uri(cfg.logger.get("tracking_uri")) if is_mlflow(cfg) else ""
    check_server(uri)
    with opening_store(uri):
        sweep_tags, done = sweep_membership(cfg)
        if done is not None:
            print(
                f"skipped: this config already finished in sweep {cfg.sweep.name} as MLflow run {done['skipped_run']}"
            )
            return done
        commit = git_commit()
        tags = {"fusion": cfg.fusion.name, "head": cfg.head.name, "fold": str(cfg.fold), "data": cfg.data.name}
        if uri:
            tracking.prepare_store(uri, cfg.logger.experiment_name, cfg.logger.get("artifact_location"))
        logger = build_logger(cfg, {**tags, "git_commit": commit, **sweep_tags, tracking.NOTE_TAG: describe(cfg)})
        run_id = logger.run_id if logger else None  # creates the run now: a failure below is recorded against it
    with stopped_by_signals() as stopped:
        try:
            return _train(cfg, logger, commit)
        except BaseException as caught:
            # SIGTERM, or Ctrl-C (which Lightning turns into SystemExit(1)), or anything else
            err = Interrupted(stopped[0]) if stopped else caught
            # a server that went away must not hide the error: these calls fail quietly once off-line
            attempt = getattr(logger, "attempt", lambda what, call: call())
            if logger:
                status = "KILLED" if isinstance(err, (Interrupted, KeyboardInterrupt)) else "FAILED"
                attempt(
                    "the error",
                    lambda: logger.experiment.set_tag(run_id, "error", f"{type(err).__name__}: {err}"[:4000]),
                )
                attempt("the run's status", lambda: logger.experiment.set_terminated(run_id, status=status))
            if isinstance(err, Interrupted):
                where = f"MLflow run {run_id} marked KILLED; " if logger else ""
                parent = sweep_tags.get(tracking.PARENT_TAG)
                if logger and parent:  # the sweep is cut too: a rerun of it redoes what did not finish
                    attempt("the sweep's status", lambda: logger.experiment.set_terminated(parent, status="KILLED"))
                    where += f"its sweep's parent run {parent} too; "
                print(f"stopped by {err}: {where}nothing of this run was kept as finished", file=sys.stderr)
                raise SystemExit(128 + err.signum) from None
            raise


def describe(cfg: DictConfig) -> str:
    """The run's description in the MLflow UI."""
    sweep = f", sweep {cfg.sweep.name}" if cfg.get("sweep", {}).get("name") else ""
    return (
        f"{cfg.fusion.name} fusion, {cfg.head.name} head, fold {cfg.fold} (slot {cfg.fold} held out), "
        f"data {cfg.data.name}, seed {cfg.seed}{sweep}. Scores: test/sequence|utterance|first/f1_weighted."
    )


class Interrupted(BaseException):
    """SIGTERM (what SLURM and `kill` send) or SIGINT (Ctrl-C) during a run."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@contextmanager
def stopped_by_signals() -> Iterator[list[int]]:
    """While the block runs, SIGTERM raises `Interrupted` and Ctrl-C is noted; yields the signals seen.
    Lightning adds its own SIGTERM handler during fit and calls this one from it."""
    seen: list[int] = []

    def on_term(signum, frame):
        seen.append(signum)
        raise Interrupted(signum)

    def on_int(signum, frame):
        seen.append(signum)
        raise KeyboardInterrupt

    if threading.current_thread() is not threading.main_thread():  # signals reach the main thread only
        yield seen
        return
    previous = signal.signal(signal.SIGTERM, on_term), signal.signal(signal.SIGINT, on_int)
    try:
        yield seen
    finally:
        signal.signal(signal.SIGTERM, previous[0])
        signal.signal(signal.SIGINT, previous[1])


def _train(cfg: DictConfig, logger, commit: str, primary: bool = True) -> dict[str, float]:
    start = time.perf_counter()
    out = output_dir(cfg)
    with writing(out):
        out.mkdir(parents=True, exist_ok=True)
    L.seed_everything(cfg.seed, workers=True, verbose=False)
    datamodule = build_datamodule(cfg)
    module = build_module(cfg)
    if cfg.checkpoint.resume_from:
        check_resume(cfg.checkpoint.resume_from, module, f"{cfg.fusion.name} fusion, {cfg.head.name} head")
    callbacks, evaluation = build_callbacks(cfg, out)
    trainer = build_trainer(cfg, callbacks, logger, out)
    if primary:
        OmegaConf.save(cfg, out / "config.yaml", resolve=True)
    if logger:
        logger.keep_journal(out)
        params = run_params(cfg, module.n_params, commit)
        write_run_record(out, logger.run_id, logger.experiment.tracking_uri, logger.experiment_id, logger.tags, params)
        logger.log_hyperparams(params)

    trainer.fit(module, datamodule=datamodule, ckpt_path=cfg.checkpoint.resume_from)
    val_loss = float(trainer.callback_metrics.get(VAL_LOSS, float("nan")))  # the last epoch's; test() resets them
    trainer.test(module, datamodule=datamodule, ckpt_path=tested_weights(callbacks), verbose=False)

    artifacts = [*evaluation.artifacts, out / "config.yaml"]
    model = None
    if cfg.checkpoint.save and primary:
        weights = out / "weights.pt"  # the tested weights, network only (load with build_model + load_state_dict)
        save_atomically(module.net.state_dict(), weights)
        if logger and log_model_wanted(cfg):
            from addressee.models.mlflow_model import log_model

            logged = []
            net, run_id = module.net, logger.run_id
            logger.attempt("the model", lambda: logged.append(log_model(logger.experiment, run_id, out, net)))
            model = logged[0] if logged else None
    scores = {**evaluation.scores, VAL_LOSS: val_loss, "epochs": float(trainer.current_epoch)}
    if cfg.get("evaluation", {}).get("explain") and primary:
        explain_tested(cfg, module.net, out, logger)
    scores["seconds"] = time.perf_counter() - start
    if logger:
        log_results(logger, artifacts, scores["seconds"])
    if primary:
        print_results(cfg, scores, module.net.classes, out, bool(logger))
    if logger and logger.summary(out):
        print(logger.summary(out), file=sys.stderr)
    if model:
        run_id = logger.run_id
        register = f"python -m addressee.tracking register --run {run_id} --name NAME"
        print(f"  MLflow model: {model} of run {run_id}  (register: {register})")
    return scores


def save_atomically(state: dict, path: Path) -> None:
    """`torch.save` to a temporary name, renamed when complete: a full disk leaves no truncated file."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with writing(path):
            torch.save(state, tmp)
            os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def explain_tested(cfg: DictConfig, net, out: Path, logger) -> None:
    """`evaluation.explain=true`: the explanations of `python -m addressee.explain` for the tested weights,
    into <run>/explain and logged to this run (docs/explain.md); `evaluation.explain_args` are its options."""
    from addressee.evaluation.explanations import default_options, explain_network, log_to_mlflow

    options = default_options(cfg.evaluation.get("explain_args"))
    name = f"{cfg.fusion.name} fusion, {cfg.head.name} head"
    metrics = explain_network(net.eval(), cfg, options, out / "explain", name)["metrics"]
    if logger:
        uri = logger.experiment.tracking_uri
        logger.attempt("the explanations", lambda: log_to_mlflow(uri, logger.run_id, out / "explain", metrics))


def log_model_wanted(cfg: DictConfig) -> bool:
    """`checkpoint.log_model`: true, false, or auto — on for a single run, off in a multirun or a named
    sweep, where every run would store its weights (≈ 350 MB with a face encoder) a second time. Only
    with `checkpoint.save` and the MLflow logger."""
    option = cfg.checkpoint.get("log_model", "auto")
    if option not in ("auto", True, False):
        raise AddresseeError("checkpoint.log_model", f"must be auto, true or false, not {option!r}")
    if not (cfg.checkpoint.save and is_mlflow(cfg)):
        return False
    return not in_sweep(cfg) if option == "auto" else option


def in_sweep(cfg: DictConfig) -> bool:
    """Whether this run is one of many: a named sweep, or a job of a Hydra multirun (`-m`)."""
    if cfg.get("sweep", {}).get("name"):
        return True
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    return HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN


def run_params(cfg: DictConfig, n_params: int, commit: str) -> dict[str, object]:
    """method §10 params first (fusion, head, fold, seed, data, n_params), then every resolved config key."""
    params = {
        "fusion": cfg.fusion.name,
        "head": cfg.head.name,
        "fold": cfg.fold,
        "seed": cfg.seed,
        "data": cfg.data.name,
        "n_params": n_params,
        "git_commit": commit,
    }
    resolved = flatten(OmegaConf.to_container(cfg, resolve=True))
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


def print_results(cfg: DictConfig, scores: dict[str, float], classes: tuple[str, ...], out: Path, logged: bool) -> None:
    print()
    print(
        f"results — {cfg.fusion.name} fusion, {cfg.head.name} head, fold {cfg.fold}, data {cfg.data.name} "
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
    if logged:
        print("  open the MLflow UI:  make ui   (then http://127.0.0.1:5000)")
