# No early stopping: train for trainer.max_epochs.
