#!/bin/bash
# Exp. 1 at reduced scale (docs/exp1/): the three models with a face encoder.
# Reduced: corpus scale 0.5 (≈ 985 sequences), faces resized to 64 px instead of 160, 4 epochs.
cd "$(dirname "$0")/../.."  # the repository root
exec .venv/bin/python train.py -m sweep=exp1 sweep.name=exp1-reduced fusion=intermediate,late,face \
  data.synthetic.scale=0.5 input.image_size=64 trainer.max_epochs=4 \
  checkpoint.save=false trainer.enable_progress_bar=false "$@"
