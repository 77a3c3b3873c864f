# `python -m addressee.estimate`: a trained model on a video or a camera (method §13, docs/serving.md).
#   python -m addressee.estimate run=RUN video=VIDEO out=DIR [utterances=CSV | speaker=left] [pose.source=...]
defaults:
  - _self_
  - mediapipe@pose.mediapipe: default
  - speech@speech: auto

run: ???  # a run folder (config.yaml + weights.pt), runs:/<run_id> or models:/<name>/<version>
video: ???  # a video file, or a camera index (0, 1, …)
backend: torch  # torch (a run) | onnxruntime (run= an ONNX export folder: python -m addressee.export)
out: ???  # output folder: estimates.csv, annotated.mp4, summary.json (+ utterances.csv: the speech it found)
utterances: null  # who speaks when: an utterance CSV as preprocessing reads it (speaker,start_ms,end_ms[,addressee])
speaker: null  # or one speaker throughout: left | right
# neither: who speaks when is found by the stream from the recording's sound and the people's mouths
# (speech, conf/speech/auto.yaml, docs/speakers.md)
labels: null  # (found speech) an annotated utterance CSV to score against: found speech's F1 and speech scores
speakers:  # the CSV's speaker names → where they stand in the robot's view
  person1: left
  person2: right
addressee_map: {}  # the CSV's addressee names → ROBOT / LEFT / RIGHT / GROUP (NAO/PLEFT/PRIGHT/GROUP are known)

pose:
  source: openpose  # openpose: read OpenPose JSON from pose.dir | mediapipe: estimate the poses in each frame
  dir: null  # (openpose) folder of *_keypoints.json, one per video frame (frame number in the name)
  normalised: false  # (openpose) true if written with --keypoint_scale 4
  # mediapipe: (mediapipe) conf/mediapipe/default.yaml, as preprocessing's pose.mediapipe

hop: 10  # frames between estimates: 10 = the paper's non-overlapping 0.8 s windows; 1–9 = a sliding window
bridge: 0  # frames without the speaker's face or pose bridged by holding the last good frame (0 = none)
annotate: true  # write annotated.mp4 (skeletons, face box, a bar per class, the running answer)
threads: null  # torch CPU threads; null = PyTorch's default
pipeline: true  # a worker thread decodes (and, with MediaPipe, poses) the next frames while this one is encoded
# with the pipeline: true = the loop decides which frames the worker poses, so the same file gives the same
# outputs every run (the worker waits on the loop: slower on some clips); false = the worker decides as it reaches each
# frame (it never waits; the outputs vary with the threads' timing); null = true for a file, false for a camera
repeatable: null
max_seconds: null  # stop after this much of the video (or, for a camera, of wall-clock time)
tracking_uri: null  # for runs:/ and models:/ (MLFLOW_TRACKING_URI wins, then this, then the project's store)
progress: true  # a progress bar over the frames

hydra:
  run:
    dir: ${outputs_dir:}/estimate/${now:%Y-%m-%d_%H-%M-%S}
  output_subdir: null
  job:
    chdir: false
