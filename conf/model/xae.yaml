# @package _global_
# XAE, the explainable model (method §14): a ViT on the face, the pose MLP to the face's size, the
# face-versus-pose attention per frame, the recurrent attention over the frames. About 0.19 M parameters.
# Sizes, rates, batch and epochs: the reference's tuned values for this model (docs/models.md).
#   python train.py model=xae fold=3
defaults:
  - /model/face@model.face: vit
  - /model/pose@model.pose: mlp
  - /model/merge@model.merge: modality_attention
  - /model/temporal@model.temporal: recurrent_attention
  - /model/classifier@model.classifier: linear
  - override /input: faces50
  - override /callbacks/stopping: none  # no stopping rule: the epochs below
  - _self_

model:
  name: xae
  face:
    embed_dim: 42
    num_classes: 185
  pose:
    hidden: 73
    out_features: 185
  merge:
    key_features: 20
    inner: 14
    activation_name: relu
  temporal:
    key_features: 20
    value_features: 81
  optimizers:  # one per part, each with its ExponentialLR stepped per epoch
    face:
      parts: [face_encoder]
      optimizer: {_target_: torch.optim.RMSprop, _partial_: true, lr: 3.791e-05, foreach: true}
      scheduler: {_target_: torch.optim.lr_scheduler.ExponentialLR, _partial_: true, gamma: 0.70807}
    pose:
      parts: [pose_encoder]
      optimizer: {_target_: torch.optim.RMSprop, _partial_: true, lr: 0.00117708, foreach: true}
      scheduler: {_target_: torch.optim.lr_scheduler.ExponentialLR, _partial_: true, gamma: 0.96882}
    merge:
      parts: [fusion.merge]
      optimizer: {_target_: torch.optim.RMSprop, _partial_: true, lr: 0.00185, foreach: true}
      scheduler: {_target_: torch.optim.lr_scheduler.ExponentialLR, _partial_: true, gamma: 0.51241}
    temporal:
      parts: [fusion.temporal, head]
      optimizer: {_target_: torch.optim.Adam, _partial_: true, lr: 6.085e-05, fused: true}
      scheduler: {_target_: torch.optim.lr_scheduler.ExponentialLR, _partial_: true, gamma: 0.9274}

data:
  batch_size: 16
  val_per_class: 0  # the final runs train on all nine other slots

trainer:
  max_epochs: 8
