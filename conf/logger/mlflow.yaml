# MLflow: a SQLite database under outputs/ (no server); MLFLOW_TRACKING_URI overrides tracking_uri.
kind: mlflow
experiment: addressee
tracking_uri: sqlite:///${outputs_dir:}/mlflow.db
artifact_location: ${outputs_dir:}/mlartifacts  # used when the experiment is first created
run_name: ${fusion.name}-${head.name}-fold${fold}
tags: {}
