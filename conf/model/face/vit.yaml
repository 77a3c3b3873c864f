# Vision Transformer on the 50×50 crop, timm's layout (addressee/models/blocks/vit.py): 4×4 patches
# (12×12 = 144; the last two pixel rows and columns unused), a class token, `num_classes` outputs.
_target_: addressee.models.blocks.vit.VisionTransformer
img_size: 50
patch_size: 4
embed_dim: 42
depth: 6
num_heads: 6
mlp_ratio: 4.0
num_classes: 185
