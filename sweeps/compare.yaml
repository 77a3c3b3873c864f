# @package _global_
# One comparison neither paper made: the 2023 model (intermediate fusion, its own protocol: method §7),
# IAE and XAE (theirs: method §14) on the same folds and seeds, scored by the same code. The report pairs
# the runs by (fold, seed) and gives each difference between models with a bootstrap confidence interval.
#   python train.py -m sweep=compare
#   python -m addressee.report --sweep compare
# A reduced run (docs/models.md): e.g. python train.py -m sweep=compare 'fold=range(3)' 'seed=range(2)'
defaults:
  - override /head: three_class  # the 2023 model with its default fusion, intermediate

sweep:
  name: compare

hydra:
  sweep:
    subdir: ${hydra.job.num}_${oc.select:fusion.name,${model.name}}_fold${fold}_seed${seed}
  sweeper:
    params:
      model: paper2023,iae,xae
      seed: range(5)
      fold: range(10)
