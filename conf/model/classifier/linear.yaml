# activation → Linear(classes) → LogSoftmax, after XAE's recurrent attention (addressee/models/blocks/heads.py)
_target_: addressee.models.blocks.heads.Classifier
hidden: null
activation_name: tanh
dropout: 0.0
activate_input: true
