# `python -m addressee.speakers`: who speaks when, found in a recording from its sound and the people's
# mouths (docs/speakers.md); writes the utterance CSV that preprocessing and `estimate` read.
#   python -m addressee.speakers video=VIDEO out=utterances.csv [pose.dir=openpose/ | pose.source=mediapipe]
defaults:
  - _self_
  - mediapipe@pose.mediapipe: default
  - speech@speech: auto

video: ???  # a video file (its audio track, or speech.audio=WAV)
out: ???  # the utterance CSV to write (speaker,start_ms,end_ms,confidence,source,…); a summary .json beside it
labels: null  # an annotated utterance CSV: the found speech scored against it (detection error, boundaries, who)
speakers:  # the annotation's speaker names → where they stand in the robot's view (for labels=)
  person1: left
  person2: right
addressee_map: {}  # the annotation's addressee names → ROBOT / LEFT / RIGHT / GROUP (for labels=)
pose:  # who is where in each frame: the bearings for the sound's direction, the heads for the mouths
  source: openpose  # openpose: read OpenPose JSON from pose.dir | mediapipe: estimate the poses in each frame
  dir: null  # (openpose) folder of *_keypoints.json, one per video frame
  normalised: false  # (openpose) true if written with --keypoint_scale 4
threads: null  # torch CPU threads (MediaPipe and ONNX Runtime keep their own); null = the default
max_seconds: null  # stop after this much of the video
progress: true  # a progress bar over the frames

hydra:
  run:
    dir: ${outputs_dir:}/speakers/${now:%Y-%m-%d_%H-%M-%S}
  output_subdir: null
  job:
    chdir: false
