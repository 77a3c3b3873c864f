#!/bin/bash
# Exp. 1 at reduced scale (docs/exp1/): pose only — corpus scale 0.5, 50 epochs (it stays near chance for its first 10–15).
cd "$(dirname "$0")/../.."  # the repository root
exec .venv/bin/python train.py -m sweep=exp1 sweep.name=exp1-reduced fusion=pose \
  data.synthetic.scale=0.5 input.image_size=64 trainer.max_epochs=50 \
  checkpoint.save=false trainer.enable_progress_bar=false "$@"
