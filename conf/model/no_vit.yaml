# @package _global_
# XAE without its ViT (method §14 ablation `no_vit`): the IAE face CNN instead, with its tuned sizes.
# Sizes, rates, batch and epochs: the reference's tuned values for this model (docs/models.md).
#   python train.py model=no_vit fold=3
defaults:
  - /model/face@model.face: cnn50
  - /model/pose@model.pose: mlp
  - /model/merge@model.merge: modality_attention
  - /model/temporal@model.temporal: recurrent_attention
  - /model/classifier@model.classifier: linear
  - override /input: faces50
  - override /callbacks/stopping: none  # no stopping rule: the epochs below
  - _self_

model:
  name: no_vit
  face:
    out_features: 152
  pose:
    out_features: 152
  merge:
    key_features: 90
    inner: 129
    activation_name: tanh
  temporal:
    key_features: 16
    value_features: 63
  optimizers:  # one per part, each with its ExponentialLR stepped per epoch
    face:
      parts: [face_encoder]
      optimizer: {_target_: torch.optim.RMSprop, _partial_: true, lr: 6.2434569476523e-06, foreach: true}
      scheduler: {_target_: torch.optim.lr_scheduler.ExponentialLR, _partial_: true, gamma: 0.9648575321102906}
    pose:
      parts: [pose_encoder]
      optimizer: {_target_: torch.optim.RMSprop, _partial_: true, lr: 0.0011578616259374792, foreach: true}
      scheduler: {_target_: torch.optim.lr_scheduler.ExponentialLR, _partial_: true, gamma: 0.8559861452524555}
    merge:
      parts: [fusion.merge]
      optimizer: {_target_: torch.optim.SGD, _partial_: true, lr: 4.674371395607875e-05, fused: true}
      scheduler: {_target_: torch.optim.lr_scheduler.ExponentialLR, _partial_: true, gamma: 0.7731060538976027}
    temporal:
      parts: [fusion.temporal, head]
      optimizer: {_target_: torch.optim.Adam, _partial_: true, lr: 0.001354478374500362, fused: true}
      scheduler: {_target_: torch.optim.lr_scheduler.ExponentialLR, _partial_: true, gamma: 0.568631393621717}

data:
  batch_size: 4
  val_per_class: 0  # the final runs train on all nine other slots

trainer:
  max_epochs: 14
