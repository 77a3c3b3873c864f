# the face embedding alone: the 2023 face-only fusion (addressee/models/blocks/merges.py)
_target_: addressee.models.blocks.merges.FaceOnly
