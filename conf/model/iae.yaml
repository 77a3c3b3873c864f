# @package _global_
# IAE, the improved non-explainable model (method §14): the face CNN and the pose MLP per frame,
# concatenated (32 + 20), a GRU(32), dropout, Linear 20, Linear 3. About 0.68 M parameters.
# Sizes, rates, batch and epochs: the reference's tuned values for this model (docs/models.md).
#   python train.py model=iae fold=3
defaults:
  - /model/face@model.face: cnn50
  - /model/pose@model.pose: mlp
  - /model/merge@model.merge: concat
  - /model/temporal@model.temporal: gru
  - /model/classifier@model.classifier: mlp
  - override /input: faces50
  - override /callbacks/stopping: none  # no stopping rule: the epochs below
  - _self_

model:
  name: iae  # every part at its YAML default sizes (conf/model/<part>/), which are IAE's
  optimizers:  # one per part, each with its ExponentialLR stepped per epoch
    face:
      parts: [face_encoder]
      optimizer: {_target_: torch.optim.RMSprop, _partial_: true, lr: 0.00018, foreach: true}
      scheduler: {_target_: torch.optim.lr_scheduler.ExponentialLR, _partial_: true, gamma: 0.75}
    pose:
      parts: [pose_encoder]
      optimizer: {_target_: torch.optim.RMSprop, _partial_: true, lr: 0.01, foreach: true}
      scheduler: {_target_: torch.optim.lr_scheduler.ExponentialLR, _partial_: true, gamma: 0.9725}
    temporal:
      parts: [fusion, head]
      optimizer: {_target_: torch.optim.Adam, _partial_: true, lr: 9e-05, fused: true}
      scheduler: {_target_: torch.optim.lr_scheduler.ExponentialLR, _partial_: true, gamma: 0.5}

data:
  batch_size: 16
  val_per_class: 0  # the final runs train on all nine other slots

trainer:
  max_epochs: 15
