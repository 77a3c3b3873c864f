# 54 pose values → hidden → out_features (addressee/models/blocks/poses.py)
_target_: addressee.models.blocks.poses.PoseMLP
out_features: 20
hidden: 32
activation_name: tanh
