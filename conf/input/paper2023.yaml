# The 2023 model's input transform (addressee/models/transform.py, method §5)
_target_: addressee.models.transform.InputTransform
image_size: 160  # 50×50 crops are resized to this before the face CNN
pose_shift: true  # training only, like the three below
invert_p: 0.1
sharpness_p: 0.2
sharpness_factor: 2.0
