# XAE's recurrent attention: a GRU's last state queries the frames; α over the frames
# (addressee/models/blocks/temporal.py)
_target_: addressee.models.blocks.temporal.RecurrentAttention
key_features: 20
value_features: 81
activation_name: tanh
query_embedding: true
kv_embedding: true
initial_state: zeros  # zeros: deterministic; random: N(0,1)/100 on every call, as the reference code
