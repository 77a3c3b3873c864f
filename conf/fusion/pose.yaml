# @package _global_
# Exp. 1.d (method §6): the pose alone, LSTM(20 → 256) (256 as the paper's Table I; the reference's CLI
# says 512, method §12); no face encoder.
defaults:
  - /model/pose@model.pose: cnn
  - /model/merge@model.merge: pose_only
  - /model/temporal@model.temporal: lstm
  - /model/classifier@model.classifier: paper2023
  - _self_

fusion:
  name: pose
model:
  face: null
  temporal:
    hidden: 256
