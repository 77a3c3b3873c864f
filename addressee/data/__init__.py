"""Data layer: sequence store, corpus readers, synthetic corpus, augmentation, folds, datamodule."""
