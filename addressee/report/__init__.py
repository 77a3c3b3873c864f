"""`python -m addressee.report`: the paper's tables and figures from a sweep's MLflow runs."""
