"""What the commands around a trained model accept: `python -m addressee.estimate` (conf/estimate.yaml),
`addressee.explain` (conf/explain.yaml, whose attribution options conf/explain_options/ shares with
training's `evaluation.explain_args`) and `addressee.export` (conf/export.yaml)."""

from pydantic import model_validator

from addressee.schemas.fields import Check, Choice, Flag, Maybe, Number, Schema, Text, Whole, is_int, refuse
from addressee.schemas.preprocess import AddresseeMap, MediaPipe, Speakers
from addressee.schemas.speech import Speech

#: A trained model: a run folder, an MLflow run or a registered model version.
Run = Text("a run folder, runs:/<run_id> or models:/<name>/<version>")
Folder = Text("a folder")
#: method §3: a window is 10 frames; estimates every `hop` of them, faces or poses bridged for `bridge`.
FRAMES_PER_SEQUENCE = 10


class ExplainOptions(Schema):
    """conf/explain_options/default.yaml: how the decisions are attributed (docs/explain.md)."""

    steps: Whole(1, "a number of integration steps ≥ 1")
    batch_size: Whole(1, "a number of sequences ≥ 1")
    max_sequences: Maybe(Whole(1, "a number of sequences ≥ 1"))
    saliency_per_class: Whole(0, "a number of overlays ≥ 0")


class ExplainData(Schema):
    """Keys merged over the run's own data config; null keeps the run's."""

    source: Maybe(Choice("synthetic", "store"))
    path: Maybe(Folder)
    val_per_class: Maybe(Whole(0, "a number of sequences ≥ 0"))


class Explain(ExplainOptions):
    run: Run
    out: Maybe(Folder)
    fold: Maybe(Whole(0, "a slot index ≥ 0"))
    data: ExplainData
    tracking_uri: Maybe(Text("a tracking URI"))
    log: Choice("auto", True, False)


class Export(Schema):
    run: Run
    out: Folder
    format: Choice("onnx", "torchscript")
    quantize: Maybe(Choice("int8"))

    @model_validator(mode="after")
    def _quantised_onnx(self):
        if self.quantize is not None and self.format != "onnx":
            raise refuse("int8 is ONNX Runtime's quantisation: use format=onnx", "quantize")
        return self


class EstimatePose(Schema):
    source: Choice("openpose", "mediapipe")
    dir: Maybe(Folder)
    normalised: Flag()
    mediapipe: MediaPipe


#: A video file, or a camera index.
Video = Check(
    "a video file or a camera index ≥ 0", lambda v: (isinstance(v, str) and v != "") or (is_int(v) and v >= 0), [1], -1
).field()


class Estimate(Schema):
    run: Run
    video: Video
    backend: Choice("torch", "onnxruntime")
    out: Folder
    utterances: Maybe(Text("an utterance CSV file"))
    speaker: Maybe(Choice("left", "right", "alone"))
    labels: Maybe(Text("an utterance CSV file"))
    speech: Speech
    speakers: Speakers
    addressee_map: AddresseeMap
    pose: EstimatePose
    hop: Whole(1, f"a number of frames from 1 to {FRAMES_PER_SEQUENCE}", FRAMES_PER_SEQUENCE)
    bridge: Whole(0, f"a number of frames from 0 to {FRAMES_PER_SEQUENCE - 1}", FRAMES_PER_SEQUENCE - 1)
    annotate: Flag()
    threads: Maybe(Whole(1))
    pipeline: Flag()
    repeatable: Maybe(Flag())
    max_seconds: Maybe(Number("a number of seconds > 0", gt=0))
    tracking_uri: Maybe(Text("a tracking URI"))
    progress: Flag()

    @model_validator(mode="after")
    def _who_speaks(self):
        if self.utterances is not None and self.speaker is not None:
            raise refuse("give at most one: an utterance CSV (utterances=CSV), or speaker=left|right|alone", "speaker")
        if self.labels is not None and (self.utterances is not None or self.speaker is not None):
            raise refuse(
                "scores found speech: leave out utterances= and speaker= (or score with utterances=)", "labels"
            )
        if self.pose.source == "openpose" and self.pose.dir is None:
            raise refuse("is not set: pose.source=openpose reads an OpenPose JSON folder", "pose.dir")
        return self
