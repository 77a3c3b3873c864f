# @package _global_
# Ablation: how much does the paper's 29× repetition of the pose vector (face 578 + 29·20 = 1,158 LSTM
# inputs, so that pose weighs about as much as the face) matter? Intermediate fusion, 3-class, ten folds.
#   python train.py -m sweep=ablation_pose_repeat
#   python -m addressee.report --sweep ablation_pose_repeat --by model.merge.pose_repeat
defaults:
  - override /fusion: intermediate

sweep:
  name: ablation_pose_repeat

hydra:
  sweep:
    subdir: ${hydra.job.num}_repeat${model.merge.pose_repeat}_fold${fold}
  sweeper:
    params:
      model.merge.pose_repeat: 1,29
      fold: range(10)
