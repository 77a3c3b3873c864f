# LeakyReLU → Linear(classes) → LogSoftmax: the 2023 model's head (method §6; addressee/models/blocks/heads.py)
_target_: addressee.models.blocks.heads.Classifier
hidden: null
activation_name: leaky_relu
dropout: 0.0
activate_input: true
