# An LSTM per modality, their outputs merged by Linear(2·out → out): the 2023 late fusion
# (addressee/models/blocks/temporal.py)
_target_: addressee.models.blocks.temporal.TwoStreamLSTM
face_hidden: 512
pose_hidden: 256
out: 128
