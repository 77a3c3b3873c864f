# Exp. 1.a, the paper's model: face ⊕ 29 × pose per frame, one LSTM (addressee/models/network.py)
name: intermediate
params:
  pose_repeat: 29  # the ablation knob: 578 + 29·20 = 1,158 LSTM inputs
  hidden: 512
  out: 128
