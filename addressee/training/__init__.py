"""Training: the pieces a run is built from (`build`), one run end to end (`run`), the paper's stopping
rule (`callbacks`) and sweeps in MLflow (`sweeps`)."""
