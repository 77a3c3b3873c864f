# @package _global_
# XAE's ViT alone (ablation `vit_only`): concatenation and a plain GRU after it.
# Sizes, rates, batch and epochs: the reference's tuned values for this model (docs/models.md).
#   python train.py model=vit_only fold=3
defaults:
  - /model/face@model.face: vit
  - /model/pose@model.pose: mlp
  - /model/merge@model.merge: concat
  - /model/temporal@model.temporal: gru
  - /model/classifier@model.classifier: mlp
  - override /input: faces50
  - override /callbacks/stopping: none  # no stopping rule: the epochs below
  - _self_

model:
  name: vit_only
  face:
    embed_dim: 30
    num_classes: 75
  pose:
    out_features: 19
  classifier:
    hidden: 59
  optimizers:  # one per part, each with its ExponentialLR stepped per epoch
    face:
      parts: [face_encoder]
      optimizer: {_target_: torch.optim.RMSprop, _partial_: true, lr: 4.884681028313674e-05, foreach: true}
      scheduler: {_target_: torch.optim.lr_scheduler.ExponentialLR, _partial_: true, gamma: 0.7903465352816105}
    pose:
      parts: [pose_encoder]
      optimizer: {_target_: torch.optim.RMSprop, _partial_: true, lr: 0.0022428527727894145, foreach: true}
      scheduler: {_target_: torch.optim.lr_scheduler.ExponentialLR, _partial_: true, gamma: 0.7781619849495032}
    temporal:
      parts: [fusion, head]
      optimizer: {_target_: torch.optim.Adam, _partial_: true, lr: 0.00016485855004184032, fused: true}
      scheduler: {_target_: torch.optim.lr_scheduler.ExponentialLR, _partial_: true, gamma: 0.9117016673619333}

data:
  batch_size: 4
  val_per_class: 0  # the final runs train on all nine other slots

trainer:
  max_epochs: 10
