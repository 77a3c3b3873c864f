# Exp. 1.b: one LSTM per modality, merged after
name: late
params:
  face_hidden: 512
  pose_hidden: 256
  out: 128
