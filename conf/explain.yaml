# `python -m addressee.explain`: why a trained model decided, per test sequence (method §13, docs/explain.md).
#   python -m addressee.explain run=RUN [out=DIR] [fold=K] [data.path=STORE ...]
defaults:
  - _self_
  - explain_options@_here_: default

run: ???  # a run folder (config.yaml + weights.pt), runs:/<run_id> or models:/<name>/<version>
out: null  # output folder; null = <the run folder>/explain
fold: null  # null = the run's own fold
data:  # set keys are merged over the run's data config (null: the run's own)
  source: null  # synthetic | store
  path: null  # a store directory (with data.source=store)
  val_per_class: null
# steps, batch_size, max_sequences, saliency_per_class: conf/explain_options/default.yaml (shared with training)
tracking_uri: null  # for runs:/ and models:/ (null: $MLFLOW_TRACKING_URI, else outputs/mlflow.db)
log: auto  # log the outputs to the run's MLflow run: auto = where it is known (runs:/, models:/, a run folder's run.json)

hydra:
  run:
    dir: ${outputs_dir:}/explain/${now:%Y-%m-%d_%H-%M-%S}
  output_subdir: null
  job:
    chdir: false
