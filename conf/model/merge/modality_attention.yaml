# XAE's face-versus-pose attention: two weights per frame (addressee/models/blocks/merges.py)
_target_: addressee.models.blocks.merges.ModalityAttention
key_features: 20
inner: 14
activation_name: relu
