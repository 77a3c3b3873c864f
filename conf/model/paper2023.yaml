# @package _global_
# The 2023 model (method §6, §7): its five parts come with its fusion (fusion=intermediate|late|face|pose,
# conf/fusion/), its two optimiser groups with conf/optim (optim=paper|reference_late): SGD for the face
# encoder, Adam for everything else, both StepLR-stepped per epoch. Its input transform: conf/input/paper2023.yaml.
defaults:
  - /fusion: intermediate
  - /optim: paper
  - _self_

model:
  name: paper2023
  optimizers:
    face:
      parts: [face_encoder]
      optimizer: ${optim.face}
      scheduler: ${optim.scheduler}
    other:
      parts: null  # every parameter no other group takes (a pose-only network has no face group to fill)
      optimizer: ${optim.other}
      scheduler: ${optim.scheduler}
  frozen: ${optim.frozen}
