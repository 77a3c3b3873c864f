# The follow-up models' input transform (addressee/models/transform50.py, method §14): the 50×50 crop as it
# is, normalised with the Vernissage face statistics; in training, per frame: rotation, colour jitter,
# Gaussian blur; per sequence: the horizontal pose shift.
_target_: addressee.models.transform50.FaceTransform50
mean: [0.5709, 0.4786, 0.4259]
std: [0.2066, 0.2014, 0.1851]
pose_shift: true
rotation: 25.0  # degrees, ±
brightness: 0.2
contrast: 0.4
saturation: 0.45
hue: 0.135
blur_kernel: 7  # 1 = no blur
blur_sigma: [0.1, 0.8]
