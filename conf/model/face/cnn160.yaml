# The 2023 face CNN on the crop resized to input.image_size (160 in the paper; addressee/models/blocks/faces.py)
_target_: addressee.models.blocks.faces.FaceCNN160
image_size: ${input.image_size}  # the input transform's resize: one size for both
hidden: 4624
embedding: 578
