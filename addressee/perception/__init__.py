"""Perception: what the robot sees and hears, turned into what the model and the speech tracker take
(method §3.3–3.6, docs/speakers.md). The lowest layer of the package above the cross-cutting modules; it
knows nothing of stores, sequences or models. Split by sense, so that each stands on its own:

    vision/       camera frames → people: video reading, the two pose sources (OpenPose JSON, MediaPipe),
                  COCO-18 keypoints and who is who, the face crop, `speaker_frame` (the one per-frame step
                  that the synthetic generator, preprocessing and serving all call), the mouths' opening
                  and motion
    audio/        sound → speech and its direction: reading a recording's sound, voice activity (the two
                  detectors, the segmenter), the microphones' geometry, direction of arrival
    who_speaks/   the two senses fused: who speaks when (the cues planned, the people's bearings, the
                  `SpeechTracker`)

`vision` and `audio` never import each other; `who_speaks` sits above both, the only place that holds a
sound and a face side by side (the import-linter contract in pyproject.toml says so).
"""

from addressee.perception.vision.frame import SpeakerFrame, speaker_frame

__all__ = ["SpeakerFrame", "speaker_frame"]
