# @package _global_
# Exp. 1 (the paper's Tables II–III, Figures 4–6): the four fusions × the ten folds, 3-class head,
# the paper's protocol (conf/config.yaml defaults = method §7).
#   python train.py -m sweep=exp1
#   python -m addressee.report --sweep exp1
# A reduced-scale run (docs/exp1/): add e.g. sweep.name=exp1-small data.synthetic.scale=0.3 trainer.max_epochs=2
defaults:
  - override /head: three_class

sweep:
  name: exp1

hydra:
  sweeper:
    params:
      fusion: intermediate,late,face,pose
      fold: range(10)
