# `python -m addressee.preprocess`: a recorded corpus → a sequence store (method §3).
#   python -m addressee.preprocess corpus.root=DIR output=STORE [annotations.format=csv] [...]
# One folder per slot under corpus.root, each with the video, the annotations and the poses.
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
  mediapipe:  # (mediapipe) MediaPipe Pose 0.10.14: BlazePose's 33 landmarks mapped to COCO-18 (README)
    max_people: 2  # passes per frame at most: each finds one person, whose box is then masked out
    model_complexity: 1  # 1 = the model inside the wheel; 0 (lite) and 2 (heavy) need their file installed
    min_detection_confidence: 0.5  # the person detector's threshold
    min_visibility: 0.5  # a landmark less visible than this (or outside the image) is undetected, (0, 0, 0)
    mask_margin: 0.15  # masked box = the visible landmarks' extent + this fraction of its longer side, each side
    # eyes: nose, eyes and ears reported only when the nose and both eyes are detected and the eyes face the
    # camera (the person's left eye on the image's right); MediaPipe puts a "visible" face on the back of a
    # head, a missing face this way | none: every face keypoint as MediaPipe reports it
    face_rule: eyes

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
