# face and pose kept apart for a temporal part per modality: the 2023 late fusion (addressee/models/blocks/merges.py)
_target_: addressee.models.blocks.merges.Apart
