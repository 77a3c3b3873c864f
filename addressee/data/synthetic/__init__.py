"""The embedded synthetic corpus (method §11), split by concern: `scene` (room, paintings, speakers),
`gaze` (the per-frame gaze script), `render` (images and detector keypoints), `corpus` (slots → a
cached store through the same per-frame step as real data), `raw` (the same slots as a recording:
video, OpenPose JSON, annotations) and `sound` (the recording's sound track, from `speech_plan`,
`formants`, `room` and `audio_files`)."""

from addressee.data.synthetic.corpus import SyntheticConfig, generate, render_slot, synthetic_store
from addressee.data.synthetic.scene import HEIGHT, WIDTH

__all__ = ["HEIGHT", "WIDTH", "SyntheticConfig", "generate", "render_slot", "synthetic_store"]
