# @package _global_
# Exp. 1.b (method §6): an LSTM per modality, their outputs concatenated and merged by Linear(256 → 128).
defaults:
  - /model/face@model.face: cnn160
  - /model/pose@model.pose: cnn
  - /model/merge@model.merge: apart
  - /model/temporal@model.temporal: two_stream_lstm
  - /model/classifier@model.classifier: paper2023
  - _self_

fusion:
  name: late
