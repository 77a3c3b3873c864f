# @package _global_
# Exp. 1.a, the paper's model (method §6): per frame the face embedding ⊕ the pose embedding repeated 29
# times, one LSTM over both. The 2023 model's parts, chosen with fusion= (conf/model/paper2023.yaml).
defaults:
  - /model/face@model.face: cnn160
  - /model/pose@model.pose: cnn
  - /model/merge@model.merge: repeat_concat
  - /model/temporal@model.temporal: lstm
  - /model/classifier@model.classifier: paper2023
  - _self_

fusion:
  name: intermediate
