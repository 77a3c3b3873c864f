# @package _global_
# XAE without its recurrent attention (ablation `no_gru`): a plain GRU, dropout, Linear 40, Linear 3.
# Sizes, rates, batch and epochs: the reference's tuned values for this model (docs/models.md).
#   python train.py model=no_gru fold=3
defaults:
  - /model/face@model.face: vit
  - /model/pose@model.pose: mlp
  - /model/merge@model.merge: modality_attention
  - /model/temporal@model.temporal: gru
  - /model/classifier@model.classifier: mlp
  - override /input: faces50
  - override /callbacks/stopping: none  # no stopping rule: the epochs below
  - _self_

model:
  name: no_gru
  face:
    embed_dim: 66
    num_classes: 13
  pose:
    out_features: 13
  merge:
    key_features: 167
    inner: 24
    activation_name: relu
  classifier:
    hidden: 40
  optimizers:  # one per part, each with its ExponentialLR stepped per epoch
    face:
      parts: [face_encoder]
      optimizer: {_target_: torch.optim.RMSprop, _partial_: true, lr: 1.141263694798195e-05, foreach: true}
      scheduler: {_target_: torch.optim.lr_scheduler.ExponentialLR, _partial_: true, gamma: 0.515198764538405}
    pose:
      parts: [pose_encoder]
      optimizer: {_target_: torch.optim.RMSprop, _partial_: true, lr: 0.007395801210552163, foreach: true}
      scheduler: {_target_: torch.optim.lr_scheduler.ExponentialLR, _partial_: true, gamma: 0.882474752727352}
    merge:
      parts: [fusion.merge]
      optimizer: {_target_: torch.optim.SGD, _partial_: true, lr: 1.770229281745425e-05, fused: true}
      scheduler: {_target_: torch.optim.lr_scheduler.ExponentialLR, _partial_: true, gamma: 0.835524861287599}
    temporal:
      parts: [fusion.temporal, head]
      optimizer: {_target_: torch.optim.Adam, _partial_: true, lr: 0.0006808440783860434, fused: true}
      scheduler: {_target_: torch.optim.lr_scheduler.ExponentialLR, _partial_: true, gamma: 0.9665343663087594}

data:
  batch_size: 16
  val_per_class: 0  # the final runs train on all nine other slots

trainer:
  max_epochs: 12
