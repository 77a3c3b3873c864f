# How a trained network's decisions are explained (docs/explain.md): `python -m addressee.explain`'s
# options (conf/explain.yaml) and training's `evaluation.explain_args` (conf/config.yaml), stated once.
steps: 32  # integration steps of integrated gradients (face saliency)
batch_size: 4  # sequences attributed at once
max_sequences: null  # explain only the first N test sequences (null = all)
saliency_per_class: 2  # face saliency overlays per true class in saliency.png
