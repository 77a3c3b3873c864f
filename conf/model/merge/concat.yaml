# face ⊕ pose per frame (addressee/models/blocks/merges.py)
_target_: addressee.models.blocks.merges.Concat
