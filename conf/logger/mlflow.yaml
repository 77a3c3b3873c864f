# MLflow (method §10): by default a SQLite database under outputs/ (no server). $MLFLOW_TRACKING_URI, when
# set, wins over tracking_uri (resolved once, in addressee.tracking).
_target_: addressee.training.journal.JournaledMLFlowLogger  # Lightning's MLFlowLogger, kept going when the server fails
experiment_name: addressee
tracking_uri: null  # null = sqlite:///<outputs>/mlflow.db
artifact_location: ${outputs_dir:}/mlartifacts  # used when the experiment is first created
run_name: ${oc.select:fusion.name,${model.name}}-${head.name}-fold${fold}
tags: {}  # extra tags; fusion, head, fold, data, git_commit (and sweep membership) are always set
