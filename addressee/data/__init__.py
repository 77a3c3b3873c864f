"""Data: the sequence store, annotations, sequences (method §3.7), the offline flip (§5), folds (§7), the
datamodule, the reference importer and the embedded synthetic corpus. Above `perception`, below `models`."""
