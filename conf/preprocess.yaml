# `python -m addressee.preprocess`: a recorded corpus → a sequence store (method §3).
#   python -m addressee.preprocess corpus.root=DIR output=STORE [annotations.format=csv] [...]
# One folder per slot under corpus.root, each with the video, the annotations and the poses.
defaults:
  - _self_
  - mediapipe@pose.mediapipe: default

corpus:
  root: ???
  slots: null  # list of slot folder names; null = every folder, sorted (fold k = the k-th)
  video: naovideo.avi  # file name inside each slot folder

annotations:
  format: vernissage_xml  # vernissage_xml | csv | elan
  vernissage_xml:  # speaker → file (40 ms entries, method §2)
    person1: annotations_person1.xml
    person2: annotations_person2.xml
  csv: utterances.csv  # speaker,start_ms,end_ms,addressee
  elan:
    file: annotations.eaf
    tiers:  # speaker → tier whose annotation values are addressees
      person1: person1
      person2: person2

addressee_map: {}  # your corpus's names → ROBOT / LEFT / RIGHT / GROUP (NAO/PLEFT/PRIGHT/GROUP are known)
speakers:  # speaker → where they stand in the robot's view
  person1: left
  person2: right

pose:
  source: openpose  # openpose: read OpenPose JSON | mediapipe: estimate them (built in, offline; `make mediapipe`)
  dir: openpose  # (openpose) folder of *_keypoints.json inside each slot folder (frame number in the name)
  normalised: false  # (openpose) true if written with --keypoint_scale 4
  # mediapipe: (mediapipe) conf/mediapipe/default.yaml, shared with the streaming estimator

flip:
  swap_keypoints: true  # method §5

output: ???  # the store directory
jobs: 1  # slots processed in parallel processes (video decoding is the bottleneck)

hydra:
  run:
    dir: ${outputs_dir:}/preprocess/${now:%Y-%m-%d_%H-%M-%S}
  output_subdir: null
  job:
    chdir: false
