"""`python -m addressee.tracking uri | link | register | sync`: the tracking URI in effect, the MLflow UI's
address of the runs table with the scores, a trained model registered, and a run folder the tracking
server missed logged afterwards.

The command of the bottom layer's package runs commands of the layers above it (the registry beside the
MLflow model, sweep runs and sync in training); nothing imports this module, so the layer contract
(pyproject.toml) lets these few imports through."""

from __future__ import annotations

import argparse

from addressee.errors import exit_on_error
from addressee.models.registry import register
from addressee.tracking import check_server, client_for, resolve_uri, view
from addressee.training.sweep_runs import DEFAULT_METRIC, register_best
from addressee.training.sync import sync


@exit_on_error
def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m addressee.tracking",
        description="The MLflow tracking URI in effect, registering a training run's logged model, and logging a "
        "finished run folder that MLflow missed.",
        epilog="A registered version loads with StreamingEstimator.from_run('models:/NAME/VERSION').",
    )
    commands = parser.add_subparsers(dest="command", required=True)
    commands.add_parser("uri", help="print $MLFLOW_TRACKING_URI, or the project's default")
    link = commands.add_parser("link", help="print the MLflow UI address of the runs table with the scores")
    link.add_argument("--experiment", default="addressee", help="the experiment (default addressee)")
    reg = commands.add_parser("register", help="register a run's logged model as a new version of a model")
    which = reg.add_mutually_exclusive_group(required=True)
    which.add_argument("--run", metavar="RUN_ID", help="the training run whose model to register")
    which.add_argument("--sweep", metavar="SWEEP_NAME", help="register the model of the sweep's best run")
    reg.add_argument("--metric", default=DEFAULT_METRIC, help=f"--sweep: higher is better (default {DEFAULT_METRIC})")
    reg.add_argument("--name", required=True, metavar="MODEL_NAME", help="the registered model (created on first use)")
    reg.add_argument("--experiment", default="addressee", help="--sweep: the experiment (default addressee)")
    syn = commands.add_parser("sync", help="log a finished run folder to MLflow (after the server failed mid-run)")
    syn.add_argument("folder", metavar="RUN_FOLDER", help="the run folder (config.yaml, run.json, predictions.csv)")
    syn.add_argument(
        "--tracking-uri", default=None, help="where to log ($MLFLOW_TRACKING_URI wins; default: run.json's)"
    )
    args = parser.parse_args(argv)
    if args.command == "uri":
        print(resolve_uri())
        return
    if args.command == "link":  # the experiment (and its view tag) made on first use, as a training run would
        uri = resolve_uri()
        check_server(uri)
        _, exp_id = client_for(uri, args.experiment)
        print(view.ui_link(exp_id, uri))
        return
    if args.command == "sync":
        done = sync(args.folder, args.tracking_uri)
        what = ", ".join(f"{done[k]} {k}" for k in ("params", "metrics", "artifacts"))
        made = " (a new run: the store no longer had the old one)" if done["new_run"] else ""
        nothing = " — nothing was missing" if not any(done[k] for k in ("params", "metrics", "artifacts")) else ""
        print(f"synced {args.folder} → MLflow run {done['run_id']}{made}: logged {what}{nothing}")
        return
    if args.run:
        uri, run = register(args.name, args.run)
    else:
        uri, run = register_best(args.name, args.sweep, args.metric, args.experiment)
    value = run.data.metrics.get(args.metric)
    score = f"{args.metric} {value:.4f}" if value is not None else f"no {args.metric}"
    print(f"registered {uri} (run {run.info.run_id}, {score})")


if __name__ == "__main__":
    main()
