"""The synthetic corpus's sound track: the voices and the room are deterministic, the speaker's mouth
follows the speech's envelope, the raw recording carries the audio (WAV and muxed) beside every rendered
frame (lossless, held over the pauses), the sound comes from the speaker's side, and a voice-activity
detector hears the speech and not the pauses."""

from __future__ import annotations

import bisect
import copy
import hashlib
import importlib.resources
import json
import wave

import av
import cv2
import numpy as np
import onnxruntime as ort
import pandas as pd
import pytest

from addressee.data.__main__ import main as data_main
from addressee.data.synthetic import SyntheticConfig, corpus, raw, render_slot
from addressee.data.synthetic.corpus import slot_scene, sound_key
from addressee.data.synthetic.raw import write_raw_slot
from addressee.data.synthetic.sound import slot_sound, speaker_voice, utterance_sound, utterance_speech
from addressee.data.synthetic.speech_plan import MAX_GAP_MS, plan_speech
from addressee.grid import FRAME_MS, HALF_MS
from addressee.perception.audio.track import RATE

SMALL = SyntheticConfig(seed=0, scale=0.05, n_slots=1)  # one slot of about 20 s
KEY = sound_key(SMALL, 0)
UTTERANCES = [(0, 0, 400.0, 1600.0), (1, 1, 2000.0, 2800.0)]  # (id, side, start_ms, end_ms)


@pytest.fixture(scope="module")
def raw_slot(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sound") / "slot00"
    write_raw_slot(SMALL, 0, folder)
    return folder


def read_wav(path):
    with wave.open(str(path)) as f:
        channels, rate, n = f.getnchannels(), f.getframerate(), f.getnframes()
        return np.frombuffer(f.readframes(n), "<i2").reshape(n, channels).T, rate


def test_same_seed_same_sound():
    speakers = slot_scene(SMALL, 0).speakers
    a = slot_sound(KEY, speakers, UTTERANCES, 3200.0)
    b = slot_sound(KEY, speakers, UTTERANCES, 3200.0)
    assert a.samples.dtype == np.float32 and a.samples.shape == (4, 3200 * RATE // 1000)
    np.testing.assert_array_equal(a.samples, b.samples)
    assert a.recording == b.recording
    other = slot_sound((1, *KEY[1:]), speakers, UTTERANCES, 3200.0)
    assert not np.allclose(other.samples, a.samples, atol=1e-3)
    assert speaker_voice(KEY, 0) != speaker_voice(KEY, 1)


def test_speech_fills_its_span_in_syllables_without_long_pauses():
    for utterance_id, (start, end) in enumerate([(0, 160), (80, 720), (1000, 2440), (240, 7440)] * 6):
        voice = speaker_voice(KEY, utterance_id % 2)
        speech = utterance_speech(KEY, utterance_id, start, end, voice)
        syllables = speech.syllables
        assert syllables[0].start_ms == start and syllables[-1].end_ms == pytest.approx(end)
        lengths = np.array([s.end_ms - s.start_ms for s in syllables])
        if end - start >= 400:
            assert 100 <= lengths.min() and lengths.max() <= 320
        # the envelope (the mouth) and the waveform both pause only briefly inside the utterance
        loud = np.flatnonzero(speech.amplitude > 0.02)
        assert _longest_run(speech.amplitude[loud[0] : loud[-1]] <= 0.02) < MAX_GAP_MS + 5
        sound = utterance_sound(KEY, utterance_id, speech, voice)
        assert sound.size == (end - start) * RATE // 1000 and np.sqrt(np.mean(sound**2)) == pytest.approx(0.1, 1e-3)
        level = 20 * np.log10(np.sqrt(np.mean(sound[: sound.size // 160 * 160].reshape(-1, 160) ** 2, 1)) + 1e-9)
        voiced = np.flatnonzero(level > -40)
        assert _longest_run(level[voiced[0] : voiced[-1]] <= -40) * 10 < 80  # 10 ms frames
        assert speech.envelope(start - 1) == 0.0 and speech.envelope(end + 1) == 0.0


def _longest_run(mask: np.ndarray) -> int:
    runs = np.diff(np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]]))))[::2]
    return int(runs.max()) if runs.size else 0


def test_the_plan_uses_its_own_generator():
    voice = speaker_voice(KEY, 0)
    a = plan_speech(np.random.default_rng(5), 0, 2000, voice)
    b = plan_speech(np.random.default_rng(5), 0, 2000, voice)
    np.testing.assert_array_equal(a.amplitude, b.amplitude)
    assert a.syllables == b.syllables


def test_speaker_mouth_follows_the_envelope_listener_mouth_closed(monkeypatch):
    """Each frame is rendered again, unblurred, as it is and with both mouths closed (from copies of the
    slot's generator): the rows that differ are the open mouth, and their count rises with the envelope."""
    real = corpus.render_frame
    seen = []

    def render(scene, frames, camera, blur, light, rng, talk):
        unblurred = [real(scene, frames, camera, 0, light, copy.deepcopy(rng), t)[0] for t in (talk, [0.0, 0.0])]
        rows = np.flatnonzero((unblurred[0] != unblurred[1]).any(axis=(1, 2)))  # the open mouth's height
        seen.append((list(talk), int(rows[-1] - rows[0] + 1) if rows.size else 0))
        return real(scene, frames, camera, blur, light, rng, talk)

    monkeypatch.setattr(corpus, "render_frame", render)
    times = []
    render_slot(SMALL, 0, on_frame=lambda image, det, speaker, addressee, u, i, t: times.append((speaker.side, u, t)))
    voices = [speaker_voice(KEY, side) for side in (0, 1)]
    starts: dict[int, float] = {}
    for _, u, t in times:
        starts.setdefault(u, t - FRAME_MS // 2)
    lengths = pd.Series([u for _, u, _ in times]).value_counts()
    drawn = []
    for (side, u, t), (talk, height) in zip(times, seen, strict=True):
        start = starts[u]
        speech = utterance_speech(KEY, u, start, start + FRAME_MS * lengths[u], voices[side])
        assert talk[side] == pytest.approx(speech.envelope(t)) and talk[1 - side] == 0.0
        drawn.append((side, talk[side], height))
    table = pd.DataFrame(drawn, columns=["side", "envelope", "height"])
    assert table["envelope"].std() > 0.1 and (table["height"][table["envelope"] < 0.02] == 0).all()
    for _, rows in table.groupby("side"):  # the drawn height is whole pixels: a rank correlation
        assert rows["envelope"].corr(rows["height"], method="spearman") > 0.9


def test_the_voice_changes_no_pose(monkeypatch):
    """The speech comes from its own generators: silencing everyone changes the mouths, not a keypoint."""
    first = []
    render_slot(SMALL, 0, on_frame=lambda image, det, *rest: first.append((image, det)))

    class Mute:
        def envelope(self, t_ms):
            return 0.0

    monkeypatch.setattr(corpus, "utterance_speech", lambda *args: Mute())
    again = []
    render_slot(SMALL, 0, on_frame=lambda image, det, *rest: again.append((image, det)))
    assert len(first) == len(again)
    for (_, da), (_, db) in zip(first, again, strict=True):
        assert len(da) == len(db) and all(np.array_equal(x, y) for x, y in zip(da, db, strict=True))
    assert sum(not np.array_equal(a, b) for (a, _), (b, _) in zip(first, again, strict=True)) > len(first) / 2


def test_raw_slot_has_the_sound_as_wav_and_in_the_video(raw_slot):
    recording = json.loads((raw_slot / "recording.json").read_text())
    assert recording["rate"] == RATE and recording["channels"] == 4 and recording["microphones"] == "nao"
    assert 0.25 <= recording["rt60_s"] <= 0.5 and 15 <= recording["snr_db"] <= 25
    frames = len(list((raw_slot / "openpose").iterdir()))
    samples, rate = read_wav(raw_slot / "naovideo.wav")
    assert rate == RATE and samples.shape == (4, frames * FRAME_MS * RATE // 1000)  # as long as the video
    assert recording["duration_ms"] == frames * FRAME_MS
    with av.open(str(raw_slot / "naovideo.avi")) as container:
        (audio,) = container.streams.audio
        assert audio.codec_context.name == "pcm_s16le" and audio.rate == RATE and audio.channels == 4
        decoded = [frame for frame in container.decode(audio)]
        assert decoded[0].pts == 0
        pcm = np.concatenate([f.to_ndarray().reshape(-1, 4) for f in decoded]).T
    np.testing.assert_array_equal(pcm, samples)
    video = cv2.VideoCapture(str(raw_slot / "naovideo.avi"))
    assert video.get(cv2.CAP_PROP_FRAME_COUNT) == frames and video.get(cv2.CAP_PROP_FPS) == 1000 / FRAME_MS


def test_the_video_holds_each_rendered_frame_losslessly_over_the_windows_it_fills(raw_slot):
    rendered = {}  # window → the digest of the frame rendered for it

    def keep(image, detections, speaker, addressee, utterance, i, time_ms):
        rendered[(time_ms - HALF_MS) // FRAME_MS] = hashlib.sha1(image.tobytes()).digest()

    render_slot(SMALL, 0, on_frame=keep)
    with av.open(str(raw_slot / "naovideo.avi")) as container:
        decoded = [hashlib.sha1(f.to_ndarray(format="bgr24").tobytes()).digest() for f in container.decode(video=0)]
    windows = sorted(rendered)
    assert len(decoded) == windows[-1] + 1
    shown = [windows[bisect.bisect_left(windows, k)] for k in range(len(decoded))]  # held over the pause before it
    assert decoded == [rendered[w] for w in shown]
    assert sum(w != k for k, w in enumerate(shown)) > len(decoded) // 10  # the slot has pauses to hold frames over


def test_the_sound_comes_from_the_speakers_side(raw_slot):
    """GCC-PHAT between the front microphones (channel 0 on the robot's left): the left person's voice
    reaches channel 0 first, the right person's channel 1."""
    recording = json.loads((raw_slot / "recording.json").read_text())
    assert recording["speakers"]["person1"]["azimuth_deg"] > 5 > -5 > recording["speakers"]["person2"]["azimuth_deg"]
    samples, _ = read_wav(raw_slot / "naovideo.wav")
    table = pd.read_csv(raw_slot / "utterances.csv")
    long = table[table["end_ms"] - table["start_ms"] >= 640]
    assert set(long["speaker"]) == {"person1", "person2"}
    for speaker, start, end in long[["speaker", "start_ms", "end_ms"]].itertuples(index=False):
        left, right = samples[:2, start * RATE // 1000 : end * RATE // 1000].astype(float)
        lead = _gcc_phat_lead(left, right)
        expected = 1 if speaker == "person1" else -1
        assert np.sign(lead) == expected, (speaker, start, lead)


def _gcc_phat_lead(a: np.ndarray, b: np.ndarray, up: int = 16) -> float:
    """How many samples `a` leads `b` by (sub-sample, within ±0.5 ms)."""
    n = a.size + b.size
    cross = np.fft.rfft(a, n) * np.conj(np.fft.rfft(b, n))
    cc = np.fft.irfft(cross / (np.abs(cross) + 1e-12), n * up)
    m = int(up * RATE * 0.0005)
    cc = np.concatenate([cc[-m:], cc[: m + 1]])
    return -(int(np.argmax(cc)) - m) / up


def test_silero_hears_the_speech_and_not_the_pauses(raw_slot):
    samples, _ = read_wav(raw_slot / "naovideo.wav")
    mono = (samples.astype(np.float32) / 32768).mean(axis=0)
    path = importlib.resources.files("silero_vad") / "data" / "silero_vad.onnx"
    options = ort.SessionOptions()
    options.intra_op_num_threads = options.inter_op_num_threads = 1
    session = ort.InferenceSession(str(path), options)
    state, context, scores = np.zeros((2, 1, 128), np.float32), np.zeros(64, np.float32), []
    for i in range(0, mono.size - 511, 512):  # 32 ms frames, each with the previous frame's last 64 samples
        chunk = mono[i : i + 512]
        inputs = {"input": np.concatenate([context, chunk])[None], "state": state, "sr": np.array(RATE, np.int64)}
        score, state = session.run(None, inputs)
        context = chunk[-64:]
        scores.append(float(score[0, 0]))
    p = np.array(scores)
    start = np.arange(p.size) * 32
    speech, near = np.zeros(p.size, bool), np.zeros(p.size, bool)
    for a, b in pd.read_csv(raw_slot / "utterances.csv")[["start_ms", "end_ms"]].itertuples(index=False):
        speech |= (start >= a) & (start + 32 <= b)
        near |= (start + 32 > a - 300) & (start < b + 300)
    assert speech.sum() > 100 and (~near).sum() > 100
    assert (p[speech] > 0.5).mean() > 0.9
    assert (p[~near] > 0.5).mean() < 0.05


def test_no_sound_flag(monkeypatch, tmp_path):
    calls = []
    monkeypatch.setattr(raw, "write_raw_corpus", lambda config, dest, **kw: calls.append(kw["sound"]) or dest)
    data_main(["raw-synthetic", str(tmp_path), "--no-sound"])
    data_main(["raw-synthetic", str(tmp_path)])
    assert calls == [False, True]


def test_a_silent_slot_has_no_audio_and_the_same_video(raw_slot, tmp_path):
    slot = tmp_path / "slot00"
    write_raw_slot(SMALL, 0, slot, sound=False)
    assert not (slot / "naovideo.wav").exists()
    assert json.loads((slot / "recording.json").read_text()) == {"camera_hfov_deg": 60.97, "mouth_backend": "pixels"}
    packets = []
    for folder in (slot, raw_slot):
        with av.open(str(folder / "naovideo.avi")) as container:
            assert len(container.streams.audio) == (folder == raw_slot) and len(container.streams.video) == 1
            packets.append([bytes(p) for p in container.demux(video=0) if p.size])
    assert len(packets[0]) == len(list((slot / "openpose").iterdir())) and packets[0] == packets[1]
