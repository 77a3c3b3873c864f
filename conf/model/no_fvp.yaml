# @package _global_
# XAE without its face-versus-pose attention (ablation `no_fvp`): the two embeddings concatenated.
# Sizes, rates, batch and epochs: the reference's tuned values for this model (docs/models.md).
#   python train.py model=no_fvp fold=3
defaults:
  - /model/face@model.face: vit
  - /model/pose@model.pose: mlp
  - /model/merge@model.merge: concat
  - /model/temporal@model.temporal: recurrent_attention
  - /model/classifier@model.classifier: linear
  - override /input: faces50
  - override /callbacks/stopping: none  # no stopping rule: the epochs below
  - _self_

model:
  name: no_fvp
  face:
    embed_dim: 180
    num_classes: 16
  pose:
    out_features: 14
  temporal:
    key_features: 35
    value_features: 102
  optimizers:  # one per part, each with its ExponentialLR stepped per epoch
    face:
      parts: [face_encoder]
      optimizer: {_target_: torch.optim.RMSprop, _partial_: true, lr: 1.463139710565001e-05, foreach: true}
      scheduler: {_target_: torch.optim.lr_scheduler.ExponentialLR, _partial_: true, gamma: 0.7826448220657637}
    pose:
      parts: [pose_encoder]
      optimizer: {_target_: torch.optim.RMSprop, _partial_: true, lr: 0.003745058952164801, foreach: true}
      scheduler: {_target_: torch.optim.lr_scheduler.ExponentialLR, _partial_: true, gamma: 0.9968216314529336}
    temporal:
      parts: [fusion, head]
      optimizer: {_target_: torch.optim.Adam, _partial_: true, lr: 9.75770287145608e-06, fused: true}
      scheduler: {_target_: torch.optim.lr_scheduler.ExponentialLR, _partial_: true, gamma: 0.9768888736304692}

data:
  batch_size: 16
  val_per_class: 0  # the final runs train on all nine other slots

trainer:
  max_epochs: 14
