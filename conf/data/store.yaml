# A sequence store on disk (from `python -m addressee.data import-reference` or `addressee.preprocess`):
#   python train.py data=store data.path=DIR
defaults:
  - synthetic
  - _self_

name: store
source: store
path: ???  # the store directory
