# dropout → Linear(hidden) → activation → Linear(classes) → LogSoftmax (addressee/models/blocks/heads.py)
_target_: addressee.models.blocks.heads.Classifier
hidden: 20
activation_name: tanh
dropout: 0.2
activate_input: false
