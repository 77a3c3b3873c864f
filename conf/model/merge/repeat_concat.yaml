# face ⊕ pose repeated pose_repeat times per frame: the 2023 intermediate fusion (addressee/models/blocks/merges.py)
_target_: addressee.models.blocks.merges.RepeatConcat
pose_repeat: 29  # the ablation knob: 578 + 29·20 = 1,158 LSTM inputs
