"""`python -m addressee.preprocess` (conf/preprocess.yaml), and the blocks it shares with the streaming
estimator: MediaPipe's settings (conf/mediapipe/default.yaml, in both as `pose.mediapipe`), who stands
where, and the corpus's addressee names."""

from addressee.labels import ADDRESSEES
from addressee.schemas.fields import Choice, Flag, ListOf, MappingOf, Maybe, Number, Probability, Schema, Text, Whole


class MediaPipe(Schema):
    """MediaPipe Pose 0.10.14 as a pose source (addressee/perception/vision/mediapipe.py, docs/preprocessing.md)."""

    max_people: Whole(1, "a number of people ≥ 1")
    model_complexity: Choice(0, 1, 2)
    min_detection_confidence: Probability()
    min_visibility: Probability()
    mask_margin: Number("a fraction of the box ≥ 0", ge=0)
    face_rule: Choice("eyes", "none")
    finder: Choice("passes", "landmarker")


#: speaker → where they stand in the robot's view (preprocessing also takes the side's index, 0 or 1).
Speakers = MappingOf(Choice("left", "right"), "a mapping of speakers to left or right")
#: the corpus's addressee names → the stored ones (method §1).
AddresseeMap = MappingOf(Choice(*ADDRESSEES), "a mapping of addressee names to " + "/".join(ADDRESSEES))


class Corpus(Schema):
    root: Text("a corpus folder")
    slots: Maybe(ListOf(Text("a slot folder name"), "a list of slot folder names", empty=False))
    video: Text("a video file name")


class Elan(Schema):
    file: Text("an ELAN file name")
    tiers: MappingOf(Text("a tier name"), "a mapping of speakers to tier names")


class Annotations(Schema):
    format: Choice("vernissage_xml", "csv", "elan")
    vernissage_xml: MappingOf(Text("a file name"), "a mapping of speakers to annotation files")
    csv: Text("a CSV file name")
    elan: Elan


class Pose(Schema):
    source: Choice("openpose", "mediapipe")
    dir: Text("a folder name inside each slot folder")
    normalised: Flag()
    mediapipe: MediaPipe


class Flip(Schema):
    swap_keypoints: Flag()


class Preprocess(Schema):
    corpus: Corpus
    annotations: Annotations
    addressee_map: AddresseeMap
    speakers: MappingOf(Choice("left", "right", 0, 1), "a mapping of speakers to left, right, 0 or 1")
    pose: Pose
    flip: Flip
    output: Text("a store folder")
    jobs: Whole(1, "a number of processes ≥ 1")
