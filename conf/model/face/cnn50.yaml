# The follow-up models' face CNN on the 50×50 crop (addressee/models/blocks/faces.py)
_target_: addressee.models.blocks.faces.FaceCNN50
out_features: 32
hidden: 256
channels: [8, 16, 32, 64]  # the reference's "large" size
activation_name: tanh
dropout: 0.2
