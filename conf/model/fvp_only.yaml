# @package _global_
# XAE's face-versus-pose attention alone (ablation `fvp_only`): the face CNN, a plain GRU after it.
# Sizes, rates, batch and epochs: the reference's tuned values for this model (docs/models.md).
#   python train.py model=fvp_only fold=3
defaults:
  - /model/face@model.face: cnn50
  - /model/pose@model.pose: mlp
  - /model/merge@model.merge: modality_attention
  - /model/temporal@model.temporal: gru
  - /model/classifier@model.classifier: mlp
  - override /input: faces50
  - override /callbacks/stopping: none  # no stopping rule: the epochs below
  - _self_

model:
  name: fvp_only
  face:
    out_features: 158
  pose:
    out_features: 158
  merge:
    key_features: 83
    inner: 116
    activation_name: relu
  classifier:
    hidden: 58
  optimizers:  # one per part, each with its ExponentialLR stepped per epoch
    face:
      parts: [face_encoder]
      optimizer: {_target_: torch.optim.RMSprop, _partial_: true, lr: 2.451015998181543e-05, foreach: true}
      scheduler: {_target_: torch.optim.lr_scheduler.ExponentialLR, _partial_: true, gamma: 0.7040027286489734}
    pose:
      parts: [pose_encoder]
      optimizer: {_target_: torch.optim.RMSprop, _partial_: true, lr: 0.002531552429262647, foreach: true}
      scheduler: {_target_: torch.optim.lr_scheduler.ExponentialLR, _partial_: true, gamma: 0.5655703412911935}
    merge:
      parts: [fusion.merge]
      optimizer: {_target_: torch.optim.Adam, _partial_: true, lr: 9.132820980623058e-05, fused: true}
      scheduler: {_target_: torch.optim.lr_scheduler.ExponentialLR, _partial_: true, gamma: 0.6881760734314196}
    temporal:
      parts: [fusion.temporal, head]
      optimizer: {_target_: torch.optim.Adam, _partial_: true, lr: 0.0015692335670628003, fused: true}
      scheduler: {_target_: torch.optim.lr_scheduler.ExponentialLR, _partial_: true, gamma: 0.6870177811515157}

data:
  batch_size: 32
  val_per_class: 0  # the final runs train on all nine other slots

trainer:
  max_epochs: 14
