# @package _global_
# Exp. 1.c (method §6): the face alone, LSTM(578 → 512); no pose encoder.
defaults:
  - /model/face@model.face: cnn160
  - /model/merge@model.merge: face_only
  - /model/temporal@model.temporal: lstm
  - /model/classifier@model.classifier: paper2023
  - _self_

fusion:
  name: face
model:
  pose: null
