# @package _global_
# XAE's six ablations (method §14), each with its own tuned sizes, rates, batch and epochs
# (conf/model/<ablation>.yaml), on the ten folds × five runs of the follow-up paper's protocol.
#   python train.py -m sweep=xae_ablations
#   python -m addressee.report --sweep xae_ablations xae_protocol
sweep:
  name: xae_ablations

hydra:
  sweep:
    subdir: ${hydra.job.num}_${model.name}_fold${fold}_seed${seed}
  sweeper:
    params:
      model: no_vit,no_fvp,no_gru,vit_only,fvp_only,gru_only
      seed: range(5)
      fold: range(10)
