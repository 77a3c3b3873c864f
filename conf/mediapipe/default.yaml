# MediaPipe Pose 0.10.14 as a pose source (pose.source=mediapipe): BlazePose's 33 landmarks mapped to COCO-18
# (addressee/perception/vision/mediapipe.py, docs/preprocessing.md). Preprocessing and the streaming estimator both
# read it as `pose.mediapipe`, so a video is posed the same way offline and on a robot.
max_people: 2  # passes per frame at most: each finds one person, whose box is then masked out
model_complexity: 1  # 1 = the model inside the wheel; 0 (lite) and 2 (heavy) need their file installed
min_detection_confidence: 0.5  # the person detector's threshold
min_visibility: 0.5  # a landmark less visible than this (or outside the image) is undetected, (0, 0, 0)
mask_margin: 0.15  # masked box = the visible landmarks' extent + this fraction of its longer side, each side
# eyes: nose, eyes and ears reported only when the nose and both eyes are detected and the eyes face the
# camera (the person's left eye on the image's right); MediaPipe puts a "visible" face on the back of a
# head, a missing face this way | none: every face keypoint as MediaPipe reports it
face_rule: eyes
# passes: the legacy solution, one person a pass, each found person masked before the next (max_people
# passes at most) | landmarker: MediaPipe Tasks' PoseLandmarker on the same networks, up to max_people in
# one pass, tracked from frame to frame (the detector runs only when someone is lost), with a masked search
# for the people its detector misses beside others; the default: on the street video of docs/benchmarks.md
# it poses people at 60–70 % of the passes' cost and finds more
finder: landmarker
