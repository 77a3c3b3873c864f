"""The synthetic corpus's sound track: each utterance spoken by a formant synthesiser, in a room, heard by
the robot's microphones (docs/synthetic.md#sound). This module draws a slot's voices and puts its sound
together; the parts are apart:

- `speech_plan`: a voice (`Voice`) and an utterance's syllables and tracks (`plan_speech`), whose
  amplitude envelope opens the rendered speaker's mouth;
- `formants`: the synthesiser that says a plan (`synthesise`);
- `room`: the shoebox room, where the microphones and speakers are (`draw_room`) and the impulse
  responses between them (`room_responses`);
- `audio_files`: the sound as a WAV and muxed into the video.

Here: each speaker's voice (`speaker_voice`, a pitch of 95–140 Hz or 170–230 Hz with its own timbre),
each utterance's plan and dry sound (`utterance_speech`, `utterance_sound`), and the slot's track
(`slot_sound`): every utterance reverberated from its speaker's place, and the robot's fan as spatially
white noise at 15–25 dB SNR.

Every draw comes from generators of its own, seeded from the slot's key and never from the slot's
random stream, so adding sound changes no pose, gaze or frame other than the mouth.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.signal import fftconvolve, lfilter

from addressee.data.synthetic.formants import synthesise
from addressee.data.synthetic.room import draw_room, room_responses
from addressee.data.synthetic.scene import Speaker
from addressee.data.synthetic.speech_plan import Speech, Voice, plan_speech
from addressee.perception.audio.microphones import NAO_CAMERA_HFOV, mic_array
from addressee.perception.audio.track import RATE

#: (seed, slot index, generator version): what every generator of a slot's sound is seeded from.
SlotKey = tuple[int, int, int]
_PLAN, _SYNTHESIS, _VOICE, _ROOM = 7, 8, 9, 10  # one generator per purpose, apart from one another

#: The mouth measure for the drawn faces (recording.json): Face Mesh finds few of them (docs/speakers.md).
MOUTH_BACKEND = "pixels"


def _rng(key: SlotKey, *stream: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([*key, *stream]))


def speaker_voice(key: SlotKey, side: int) -> Voice:
    """Speaker `side`'s voice in the slot of `key`: a lower or higher voice, with its own timbre."""
    rng = _rng(key, _VOICE, side)
    high = rng.random() < 0.5
    return Voice(
        f0_hz=float(rng.uniform(170, 230) if high else rng.uniform(95, 140)),
        formant_scale=float(rng.uniform(1.12, 1.22) if high else rng.uniform(0.95, 1.05)),
        breathiness=float(rng.uniform(0.03, 0.12)),
        jitter=float(rng.uniform(0.005, 0.015)),
        shimmer=float(rng.uniform(0.03, 0.08)),
        open_quotient=float(rng.uniform(0.5, 0.7)),
        tempo=float(rng.uniform(4.2, 5.5)),
    )


def utterance_speech(key: SlotKey, utterance_id: int, start_ms: float, end_ms: float, voice: Voice) -> Speech:
    """The plan of utterance `utterance_id` of the slot of `key`: what the renderer's mouth and the
    synthesiser both follow."""
    return plan_speech(_rng(key, _PLAN, utterance_id), start_ms, end_ms, voice)


def utterance_sound(key: SlotKey, utterance_id: int, speech: Speech, voice: Voice, rate: int = RATE) -> np.ndarray:
    """The dry (unreverberated) waveform of utterance `utterance_id`, RMS 0.1."""
    return synthesise(speech, voice, _rng(key, _SYNTHESIS, utterance_id), rate)


@dataclass(frozen=True)
class SlotSound:
    samples: np.ndarray  # float32 [channels, n], audio sample 0 at video time 0
    rate: int
    recording: dict  # what recording.json says: the array, the room, where each speaker stood


def slot_sound(
    key: SlotKey,
    speakers: Sequence[Speaker],
    utterances: Sequence[tuple[int, int, float, float]],
    duration_ms: float,
    microphones: str = "nao",
    hfov_deg: float = NAO_CAMERA_HFOV,
    rate: int = RATE,
) -> SlotSound:
    """The slot's sound track as the robot's microphones hear it: every utterance (utterance id, speaker's
    side, start_ms, end_ms) spoken by its speaker's voice at their place in the room, reverberated, with
    the fan's noise; `duration_ms` long. Speech is at -26 dBFS RMS (over the utterances, all channels)."""
    array = mic_array(microphones)
    room = draw_room(_rng(key, _ROOM), speakers, hfov_deg)
    responses = room_responses(room, array.positions, rate)
    voices = [speaker_voice(key, person.side) for person in speakers]
    n = int(round(duration_ms * rate / 1000.0))
    mix = np.zeros((array.channels, n), np.float32)
    speaking = np.zeros(n, bool)
    for utterance_id, side, start_ms, end_ms in utterances:
        speech = utterance_speech(key, utterance_id, start_ms, end_ms, voices[side])
        dry = utterance_sound(key, utterance_id, speech, voices[side], rate)
        a = int(round(start_ms * rate / 1000.0))
        speaking[a : a + dry.size] = True
        for m, response in enumerate(responses[side]):
            wet = fftconvolve(dry, response)[: max(0, n - a)]
            mix[m, a : a + wet.size] += wet
    power = float(np.mean(mix[:, speaking] ** 2)) if speaking.any() else 1.0
    # the fan: independent at each microphone (diffuse), white noise through a one-pole low-pass: a rumble
    # 15 dB stronger at 0 Hz than at 8 kHz
    white = _rng(key, _ROOM, 1).standard_normal((array.channels, n), dtype=np.float32)
    fan = lfilter(np.array([1.0], np.float32), np.array([1.0, -0.7], np.float32), white, axis=1).astype(np.float32)
    fan *= np.float32(math.sqrt(power / 10 ** (room.snr_db / 10) / float(np.mean(fan**2))))
    fan += mix
    fan *= np.float32(10 ** (-26 / 20) / math.sqrt(power))
    samples = np.clip(fan, -1.0, 1.0)
    recording = {
        "camera_hfov_deg": hfov_deg,
        "microphones": array.name,
        "microphone_positions_m": array.positions.round(4).tolist(),
        "mouth_backend": MOUTH_BACKEND,
        "rate": rate,
        "channels": array.channels,
        "duration_ms": float(duration_ms),
        "room_m": list(room.size_m),
        "camera_in_room_m": list(room.camera_m),
        "rt60_s": round(room.rt60_s, 3),
        "snr_db": round(room.snr_db, 2),
        "speakers": {
            person.name.rsplit("-", 1)[1]: {
                "azimuth_deg": round(p.azimuth_deg, 2),
                "elevation_deg": round(p.elevation_deg, 2),
                "distance_m": round(p.distance_m, 3),
            }
            for person, p in zip(speakers, room.speakers, strict=True)
        },
    }
    return SlotSound(samples, rate, recording)
