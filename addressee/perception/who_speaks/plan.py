"""Which cues find who speaks (docs/speakers.md), decided once from the config and what the recording has:
its audio's channels, and the `recording.json` beside it (the camera's field of view, the microphones,
the mouth measure)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from addressee.errors import AddresseeError
from addressee.perception.audio.microphones import NAO_CAMERA_HFOV, MicArray, mic_array

CUES = ("auto", "sound", "sight", "both")


def recording_sidecar(video: str | int | Path | None) -> dict:
    """`recording.json` beside a recording (the synthetic corpus writes one; any recorder may): the camera's
    field of view (`camera_hfov_deg`), the microphones (`microphones`: a preset or positions) and the mouth
    measure that suits its faces (`mouth_backend`), each used where the config leaves it null. {} when
    there is none."""
    if video is None or isinstance(video, int) or str(video).isdigit():
        return {}
    path = Path(video).with_name("recording.json")
    if not path.is_file():
        return {}
    try:
        return dict(json.loads(path.read_text()))
    except (OSError, ValueError, TypeError) as err:
        raise AddresseeError(path, f"is not a readable JSON object ({err})") from None


@dataclass(frozen=True)
class Plan:
    """Which cues run, decided once from the config and what the recording has."""

    voice: bool  # audio is there: voice activity says when
    sound: bool  # direction of arrival says who
    sight: bool  # the mouths say who (and when, without voice)
    microphones: MicArray | None
    hfov_deg: float
    mouth_backend: str = "facemesh"
    notes: tuple[str, ...] = ()  # what was left out, and why (a live microphone without the channels named)

    @property
    def source(self) -> str:
        return "+".join(c for c, on in (("sound", self.sound), ("sight", self.sight)) if on)


def plan_cues(settings: dict, channels: int, sidecar: dict, where: str) -> Plan:
    """The cues to run: `channels` is the audio's channel count (0: no audio). One line naming `where` when
    the config asks for what the recording cannot give."""
    cues = settings["cues"]
    if cues not in CUES:
        raise AddresseeError("speech.cues", f"is {cues!r}; expected one of {', '.join(CUES)}")
    direction = settings["direction"]
    microphones = direction.get("microphones")
    if microphones is None:
        microphones = sidecar.get("microphones")
    hfov = direction.get("camera_hfov_deg") or sidecar.get("camera_hfov_deg") or NAO_CAMERA_HFOV
    want_sound = cues in ("sound", "both") or (cues == "auto" and channels >= 2 and microphones is not None)
    if want_sound:
        if channels == 0:
            raise AddresseeError(where, f"has no audio track, and speech.cues={cues} finds the speaker by sound")
        if channels == 1:
            raise AddresseeError(
                where, f"has a mono audio track: speech.cues={cues} needs two or more microphones for a direction"
            )
        if microphones is None:
            raise AddresseeError(
                "speech.direction.microphones",
                f"is not set, and {where} has no recording.json naming them: give stereo, nao or positions",
            )
    array = mic_array(microphones, "speech.direction.microphones") if want_sound else None
    notes: tuple[str, ...] = ()
    if array is not None and array.channels != channels and cues == "auto" and where.startswith("mic:"):
        # live, and the direction only where it can be had: the loop runs on, without it
        notes = (
            f"{where} gives {channels} channel(s), the geometry {array.name!r} has {array.channels}: no direction",
        )
        want_sound, array = False, None
    if array is not None:
        array.check_channels(channels, where)
    sight = cues in ("sight", "both", "auto")  # auto: the mouth beside the direction, or alone
    mouth = settings["mouth"].get("backend") or sidecar.get("mouth_backend") or "facemesh"
    return Plan(channels > 0, want_sound, sight, array, float(hfov), str(mouth), notes)
