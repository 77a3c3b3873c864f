# The reference implementation's late-fusion setup (method §12): its optimisers for the late-fusion LSTMs and
# its final layers (merge 256→128 and 128→C) are built over the parameters of *other* model instances, so
# only the two CNNs ever train. The paper's late-fusion numbers come from that setup.
#   python train.py fusion=late optim=reference_late
defaults:
  - paper
  - _self_

frozen: [fusion, head]  # AddresseeNet.fusion (both LSTMs, their projections, the merge) and .head
