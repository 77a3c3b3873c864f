"""Perception: camera frames → the speaker's face crop and COCO-18 pose (method §3.3–3.6).

The lowest layer of the package: video reading, the two pose sources (OpenPose JSON, MediaPipe), who is
who, the face crop, and `speaker_frame`, the one per-frame step that the synthetic generator,
preprocessing and serving all call. It knows nothing of stores, sequences or models.
"""

from addressee.perception.frame import SpeakerFrame, speaker_frame

__all__ = ["SpeakerFrame", "speaker_frame"]
