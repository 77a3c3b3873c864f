# The 2023 pose CNN along the keypoint axis, 18 × 3 → 20 (addressee/models/blocks/poses.py)
_target_: addressee.models.blocks.poses.PoseCNN
embedding: 20
