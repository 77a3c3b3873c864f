# @package _global_
# XAE's recurrent attention alone (ablation `gru_only`): the face CNN and concatenation before it.
# Sizes, rates, batch and epochs: the reference's tuned values for this model (docs/models.md).
#   python train.py model=gru_only fold=3
defaults:
  - /model/face@model.face: cnn50
  - /model/pose@model.pose: mlp
  - /model/merge@model.merge: concat
  - /model/temporal@model.temporal: recurrent_attention
  - /model/classifier@model.classifier: linear
  - override /input: faces50
  - override /callbacks/stopping: none  # no stopping rule: the epochs below
  - _self_

model:
  name: gru_only
  face:
    out_features: 37
  pose:
    out_features: 23
  temporal:
    key_features: 62
    value_features: 53
  optimizers:  # one per part, each with its ExponentialLR stepped per epoch
    face:
      parts: [face_encoder]
      optimizer: {_target_: torch.optim.RMSprop, _partial_: true, lr: 1.573412377990971e-05, foreach: true}
      scheduler: {_target_: torch.optim.lr_scheduler.ExponentialLR, _partial_: true, gamma: 0.9885493012716524}
    pose:
      parts: [pose_encoder]
      optimizer: {_target_: torch.optim.RMSprop, _partial_: true, lr: 0.003571488805052918, foreach: true}
      scheduler: {_target_: torch.optim.lr_scheduler.ExponentialLR, _partial_: true, gamma: 0.6521010094542268}
    temporal:
      parts: [fusion, head]
      optimizer: {_target_: torch.optim.Adam, _partial_: true, lr: 0.004611480725933471, fused: true}
      scheduler: {_target_: torch.optim.lr_scheduler.ExponentialLR, _partial_: true, gamma: 0.6204113849369908}

data:
  batch_size: 16
  val_per_class: 0  # the final runs train on all nine other slots

trainer:
  max_epochs: 8
