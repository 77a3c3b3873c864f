"""conf/speech/auto.yaml: how speech is found from a recording (`python -m addressee.speakers`, and
`python -m addressee.estimate` without an utterance CSV; docs/speakers.md)."""

from pydantic import model_validator

from addressee.schemas.fields import (
    Check,
    Choice,
    Flag,
    Maybe,
    Number,
    Probability,
    Schema,
    Text,
    Whole,
    is_number,
    refuse,
)
from addressee.schemas.preprocess import AddresseeMap, MediaPipe, Speakers


def _positions(value) -> bool:
    """A preset's name, or at least two [x, y, z] positions in metres (perception.audio.microphones.mic_array
    checks the name and the geometry, where the presets live)."""
    if isinstance(value, str):
        return value != ""
    return (
        isinstance(value, list)
        and len(value) >= 2
        and all(isinstance(p, list) and len(p) in (2, 3) and all(is_number(v) for v in p) for p in value)
    )


Microphones = Check(
    "a microphone preset (stereo, nao) or positions [[x, y, z], ...] in metres, one per microphone",
    _positions,
    "",
    [[0.0, 0.0, 0.0]],
).field()


class Voice(Schema):
    backend: Choice("silero", "webrtc")
    onset: Probability()
    offset: Probability()
    min_speech_ms: Number("a duration in ms ≥ 0", ge=0)
    min_silence_ms: Number("a duration in ms ≥ 0", ge=0)
    pad_ms: Number("a duration in ms ≥ 0", ge=0)
    webrtc_mode: Choice(0, 1, 2, 3)
    threads: Whole(1, "a number of threads from 1 to 256", 256)

    @model_validator(mode="after")
    def _hysteresis(self):
        if not 0 < self.offset < self.onset:
            raise refuse(f"is {self.offset}: the offset threshold must be above 0 and below the onset's", "offset")
        return self


class Direction(Schema):
    microphones: Maybe(Microphones)
    camera_hfov_deg: Maybe(Number("a field of view in degrees in (0, 180)", gt=0, le=179))
    method: Choice("srp", "gcc-phat")
    nfft: Whole(64, "a power of two ≥ 64")
    freq_low: Number("a frequency in Hz > 0", gt=0)
    freq_high: Number("a frequency in Hz ≤ 8000 (half of 16 kHz)", gt=0, le=8000)

    @model_validator(mode="after")
    def _band(self):
        if self.freq_low >= self.freq_high:
            raise refuse(f"is {self.freq_low} Hz: the band's low end must be under freq_high", "freq_low")
        if self.nfft & (self.nfft - 1):
            raise refuse(f"is {self.nfft}; expected a power of two ≥ 64", "nfft")
        return self


class Mouth(Schema):
    backend: Maybe(Choice("facemesh", "pixels"))
    threshold: Maybe(Number("a speaking score > 0", gt=0))


class Speech(Schema):
    cues: Choice("auto", "sound", "sight", "both")
    audio: Maybe(Text("a WAV file, or mic:<device index>"))
    decide_ms: Number("a duration in ms ≥ 0", ge=0)
    split_turns: Flag()
    voice: Voice
    direction: Direction
    mouth: Mouth


class SpeakersPose(Schema):
    source: Choice("openpose", "mediapipe")
    dir: Maybe(Text("a folder"))
    normalised: Flag()
    mediapipe: MediaPipe


class FindSpeakers(Schema):
    """conf/speakers.yaml: `python -m addressee.speakers`."""

    video: Text("a video file")
    out: Text("a CSV file to write")
    labels: Maybe(Text("an utterance CSV file"))
    speakers: Speakers
    addressee_map: AddresseeMap
    pose: SpeakersPose
    threads: Maybe(Whole(1))
    max_seconds: Maybe(Number("a number of seconds > 0", gt=0))
    progress: Flag()
    speech: Speech

    @model_validator(mode="after")
    def _pose_folder(self):
        if self.pose.source == "openpose" and self.pose.dir is None:
            raise refuse("is not set: pose.source=openpose reads an OpenPose JSON folder", "pose.dir")
        return self
