# method §7: SGD for the face encoder, Adam for everything else, both StepLR(40, 0.1) stepped per epoch.
# Built by addressee.training.build.build_module (AddresseeModule's face_optimizer / other_optimizer).
# fused: torch's one-kernel step (the same update to float rounding; docs/training.md#fused-optimiser-steps-and-kept-memory).
face:
  _target_: torch.optim.SGD
  _partial_: true
  lr: 1.0e-3
  momentum: 0.9
  weight_decay: 5.0e-3
  fused: true
other:
  _target_: torch.optim.Adam
  _partial_: true
  lr: 1.0e-3
  weight_decay: 0.0
  fused: true
scheduler:
  _target_: torch.optim.lr_scheduler.StepLR
  _partial_: true
  step_size: 40
  gamma: 0.1
frozen: []  # network modules left out of both optimisers (they keep their initial weights)
