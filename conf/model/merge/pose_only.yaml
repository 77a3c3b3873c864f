# the pose embedding alone: the 2023 pose-only fusion (addressee/models/blocks/merges.py)
_target_: addressee.models.blocks.merges.PoseOnly
