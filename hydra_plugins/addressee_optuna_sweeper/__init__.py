"""The project's Optuna sweeper for Hydra (`hydra/sweeper=optuna`, `sweep=optuna`): today's Optuna, a study
kept in a storage (resumable, shared by parallel sweeps), pruning through Lightning. docs/sweeps.md."""
