"""Vision: camera frames → people (method §3.3–3.5). `video` reads a recording's frames; `openpose` and
`mediapipe` give every person's COCO-18 pose in pixels; `keypoints` normalises them and tells who is who;
`face` crops the speaker's face and `frame` is the per-frame step built on them; `mouth_opening` measures
a mouth in one frame and `mouth_motion` how much it moves over time."""
