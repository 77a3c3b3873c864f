"""Reading a recording's sound and finding speech in it: the segmenter's rules against Silero's own
offline code, streaming against offline, both detectors on silence, noise and voiced sound, and every
bad file and setting tried with its message."""

from __future__ import annotations

import av
import numpy as np
import pytest
import scipy.io.wavfile
from scipy.signal import lfilter, resample_poly

from addressee.errors import AddresseeError
from addressee.perception.audio.track import RATE, AudioChunks, has_audio, read_audio, resample
from addressee.perception.audio.vad import SileroVAD
from addressee.perception.audio.voice import VoiceActivity, VoiceConfig, VoiceEvent, detect_speech, segments

FRAME = 512  # Silero's frame: 32 ms at 16 kHz


def score_is_signal(chunk: np.ndarray) -> float:
    """A stand-in detector: a frame's score is its mean sample, so a test writes the scores as the sound."""
    return float(chunk.mean())


def scores_to_signal(scores: list[float], frame: int = FRAME) -> np.ndarray:
    return np.repeat(np.asarray(scores, dtype=np.float32), frame)


def run(scores: list[float], config: VoiceConfig | None = None) -> list[VoiceEvent]:
    stream = VoiceActivity(config or VoiceConfig(), model=score_is_signal)
    return stream.push(scores_to_signal(scores), 0.0) + stream.flush()


def vowels(seconds: float, seed: int = 0) -> np.ndarray:
    """Voiced, speech-like sound: a glottal pulse train at ~120 Hz through three vowel formants, in
    250 ms syllables with a rise-and-fall envelope; float32 at 16 kHz, peak 0.3."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * RATE)) / RATE
    phase = 2 * np.pi * np.cumsum(120.0 * (1 + 0.1 * np.sin(2 * np.pi * 0.7 * t))) / RATE
    source = np.sum([np.cos(k * phase) / k for k in range(1, 40)], axis=0)
    formants = [(700, 1200, 2600), (300, 2300, 3000), (500, 900, 2500), (400, 2000, 2600)]
    out = np.zeros_like(t)
    syllable = RATE // 4
    for begin in range(0, t.size - syllable + 1, syllable):
        piece = source[begin : begin + syllable]
        for freq, width in zip(formants[rng.integers(4)], (80, 100, 120), strict=True):
            radius = np.exp(-np.pi * width / RATE)
            out[begin : begin + syllable] += lfilter(
                [1 - radius], [1, -2 * radius * np.cos(2 * np.pi * freq / RATE), radius**2], piece
            )
        out[begin : begin + syllable] *= np.sin(np.pi * np.arange(syllable) / syllable) ** 0.7
    return (0.3 * out / np.abs(out).max()).astype(np.float32)


def speech_in_silence() -> np.ndarray:
    """1 s of silence, 2 s of `vowels`, 1 s of silence."""
    return np.concatenate([np.zeros(RATE), vowels(2.0), np.zeros(RATE)]).astype(np.float32)


# --- the segmenter, with scores written as the signal ---------------------------------------------------


def test_one_segment_padded_with_the_times_it_was_known():
    # speech frames 10–29 (320–960 ms): start 320 − 30; the pause from 960 ends it at frame 34
    # (1088 − 960 ≥ 100 ms), padded to 990; the start is sure once the earliest possible end (the next
    # frame) is more than 250 ms after 320: after frame 17, at 576 ms
    events = run([0.0] * 10 + [0.9] * 20 + [0.0] * 20)
    assert events == [VoiceEvent("start", 290.0, 576.0), VoiceEvent("end", 990.0, 1120.0)]
    stream = VoiceActivity(VoiceConfig(), model=score_is_signal)
    assert stream.push(scores_to_signal([0.0] * 10 + [0.9] * 3), 0.0) == [] and stream.active  # not yet sure
    stream.push(scores_to_signal([0.0] * 5), 416.0)
    assert not stream.active and stream.flush() == []  # 96 ms of speech: a blip


def test_hysteresis_between_onset_and_offset():
    speech, middle = [0.9] * 10, [0.4] * 10  # 0.4: below onset 0.5, above offset 0.35 → speech goes on
    assert segments(run([0.0] * 10 + speech + middle + speech + [0.0] * 20)) == [(290.0, 1310.0)]
    low = [0.3] * 10  # below offset for 320 ms ≥ min_silence → two segments, each fully padded
    assert segments(run([0.0] * 10 + speech + low + speech + [0.0] * 20)) == [(290.0, 670.0), (930.0, 1310.0)]
    # onset raised above the speech frames' 0.9: nothing starts
    assert run([0.0] * 10 + speech + [0.0] * 20, VoiceConfig(onset=0.95, offset=0.5)) == []


def test_blips_shorter_than_min_speech_are_dropped():
    assert run([0.0] * 10 + [0.9] * 5 + [0.0] * 20) == []  # 160 ms
    # 320 ms is kept; with min_speech 400 ms it is not
    assert len(run([0.0] * 10 + [0.9] * 10 + [0.0] * 20)) == 2
    assert run([0.0] * 10 + [0.9] * 10 + [0.0] * 20, VoiceConfig(min_speech_ms=400)) == []
    assert run([0.0] * 10 + [0.9] * 10 + [0.0] * 20, VoiceConfig(min_speech_ms=320)) == []  # kept: longer than


def test_pauses_shorter_than_min_silence_are_bridged():
    speech = [0.9] * 10
    assert segments(run([0.0] * 10 + speech + [0.0] * 2 + speech + [0.0] * 20)) == [(290.0, 1054.0)]  # 64 ms
    # with min_silence 30 ms the second frame of the pause (32 ms after its first) ends the segment
    split = segments(run([0.0] * 10 + speech + [0.0] * 2 + speech + [0.0] * 20, VoiceConfig(min_silence_ms=30)))
    assert split == [(290.0, 670.0), (674.0, 1054.0)]


def test_close_segments_share_the_gap_and_the_first_end_waits_for_the_second_start():
    # pad 100 ms: the 160 ms gap (640–800) is under twice the padding, so each side takes 80 ms; the first
    # end can only be said once the second segment is sure (after frame 32, at 1056 ms), and the second
    # once no segment can start within 200 ms of its end at 1120 (at 1344 ms)
    speech = [0.9] * 10
    events = run([0.0] * 10 + speech + [0.0] * 5 + speech + [0.0] * 20, VoiceConfig(pad_ms=100))
    assert events == [
        VoiceEvent("start", 220.0, 576.0),
        VoiceEvent("end", 720.0, 1056.0),
        VoiceEvent("start", 720.0, 1056.0),
        VoiceEvent("end", 1220.0, 1344.0),
    ]


def test_the_stream_end_closes_an_open_segment():
    # speech to the end: closed at the end of the samples (Silero's rule), or by the pause when flush is
    # given a later time
    stream = VoiceActivity(VoiceConfig(), model=score_is_signal)
    events = stream.push(scores_to_signal([0.0] * 10 + [0.9] * 20), 0.0) + stream.flush()
    assert segments(events) == [(290.0, 960.0)]
    assert events[-1].known_ms == 960.0
    events = stream.push(scores_to_signal([0.0] * 10 + [0.9] * 20), 0.0) + stream.flush(2000.0)
    assert segments(events) == [(290.0, 990.0)]


def test_segments_are_silero_get_speech_timestamps_sample_for_sample():
    """Oracle: Silero's own offline state machine on random score sequences and settings, against the
    stream fed in random chunks and flushed."""
    from silero_vad.utils_vad import get_speech_timestamps_from_probs

    rng = np.random.default_rng(0)
    for _ in range(300):
        scores: list[float] = []
        while len(scores) < 120:
            level = rng.choice([0.05, 0.4, 0.45, 0.6, 0.95])
            scores += list(np.clip(level + rng.normal(0, 0.15, int(rng.integers(1, 15))), 0, 1))
        scores = [float(s) for s in scores[: int(rng.integers(1, 120))]]
        signal = scores_to_signal(scores)[: (len(scores) - 1) * FRAME + int(rng.integers(1, FRAME + 1))]
        scores[-1] = score_is_signal(np.pad(signal[-(signal.size % FRAME or FRAME) :], (0, -signal.size % FRAME)))
        config = VoiceConfig(
            onset=float(rng.choice([0.5, 0.6])),
            offset=float(rng.choice([0.2, 0.35, 0.45])),
            min_speech_ms=float(rng.choice([0, 64, 250])),
            min_silence_ms=float(rng.choice([0, 32, 100, 300])),
            pad_ms=float(rng.choice([0, 30, 64, 100, 250])),
        )
        expected = [
            (found["start"] / 16, found["end"] / 16)
            for found in get_speech_timestamps_from_probs(
                scores,
                threshold=config.onset,
                neg_threshold=config.offset,
                min_speech_duration_ms=config.min_speech_ms,
                min_silence_duration_ms=config.min_silence_ms,
                speech_pad_ms=config.pad_ms,
                audio_length_samples=signal.size,
            )
        ]
        stream, events, at = VoiceActivity(config, model=score_is_signal), [], 0
        while at < signal.size:
            size = int(rng.integers(1, 2000))
            events += stream.push(signal[at : at + size], at / 16)
            at += size
        events += stream.flush()
        assert segments(events) == expected
        assert [e.kind for e in events] == ["start", "end"] * len(expected)
        assert all(a.known_ms <= b.known_ms for a, b in zip(events, events[1:], strict=False))
        assert detect_speech(signal, RATE, config, model=score_is_signal) == expected


def test_chunk_size_and_clock_do_not_change_the_events():
    scores = [0.0] * 10 + [0.9] * 20 + [0.4] * 5 + [0.1] * 8 + [0.8] * 30 + [0.0] * 15
    signal = scores_to_signal(scores)[:-100]

    def events_in_chunks(size: int, origin: float) -> list[VoiceEvent]:
        stream = VoiceActivity(VoiceConfig(), model=score_is_signal)
        out: list[VoiceEvent] = []
        for begin in range(0, signal.size, size):
            out += stream.push(signal[begin : begin + size], origin + 1000.0 * begin / RATE)
        return out + stream.flush()

    whole = events_in_chunks(signal.size, 0.0)
    assert len(whole) == 4
    assert events_in_chunks(160, 0.0) == whole  # 10 ms
    assert events_in_chunks(RATE, 0.0) == whole  # 1 s
    shifted = events_in_chunks(160, 5000.0)
    assert [(e.time_ms - 5000.0, e.known_ms - 5000.0) for e in shifted] == [(e.time_ms, e.known_ms) for e in whole]


def test_a_push_that_does_not_follow_on_is_refused():
    stream = VoiceActivity(VoiceConfig(), model=score_is_signal)
    stream.push(np.zeros(1600, dtype=np.float32), 0.0)
    with pytest.raises(ValueError, match="do not follow on"):
        stream.push(np.zeros(1600, dtype=np.float32), 500.0)  # the stream is at 100 ms
    stream.flush()
    assert stream.push(np.zeros(1600, dtype=np.float32), 500.0) == []  # after a flush: a new stream


@pytest.mark.parametrize(
    ("values", "key", "says"),
    [
        ({"backend": "pyannote"}, "speech.voice.backend", "is 'pyannote'; expected silero or webrtc"),
        ({"onset": 0.3}, "speech.voice.offset", "is 0.35: the offset threshold must be above 0 and below the onset's"),
        ({"onset": 0.5, "offset": 0.5}, "speech.voice.offset", "is 0.5: the offset threshold must be above 0"),
        ({"onset": 1.5}, "speech.voice.onset", "must be a probability from 0 to 1, not 1.5"),
        ({"offset": 0.0}, "speech.voice.offset", "is 0.0: the offset threshold must be above 0"),
        ({"min_speech_ms": -1}, "speech.voice.min_speech_ms", "must be a duration in ms ≥ 0, not -1"),
        ({"pad_ms": float("nan")}, "speech.voice.pad_ms", "must be a duration in ms ≥ 0, not nan"),
        ({"min_silence_ms": "100"}, "speech.voice.min_silence_ms", "must be a duration in ms ≥ 0, not '100'"),
        ({"webrtc_mode": 4}, "speech.voice.webrtc_mode", "is 4; expected 0, 1, 2 or 3"),
        ({"webrtc_mode": True}, "speech.voice.webrtc_mode", "is true; expected 0, 1, 2 or 3"),
        ({"threads": 0}, "speech.voice.threads", "must be a number of threads from 1 to 256, not 0"),
    ],
)
def test_bad_settings_name_their_key(values, key, says):
    """A Python caller's settings are checked by the same schema as a command's (schemas/speech.py `Voice`)."""
    with pytest.raises(AddresseeError) as caught:
        VoiceConfig(**values)
    assert caught.value.where == key
    assert says in caught.value.problem
    assert "\n" not in str(caught.value)


# --- the detectors ----------------------------------------------------------------------------------------


def test_silero_is_its_own_onnx_wrapper_and_get_speech_timestamps():
    """Oracle: the silero-vad package's OnnxWrapper (torch) on the same sound gives the same scores, bit
    for bit, and its get_speech_timestamps the same segments."""
    import torch
    from silero_vad import get_speech_timestamps, load_silero_vad

    sound = speech_in_silence()
    sound[: RATE // 2] += 0.01 * np.random.default_rng(0).standard_normal(RATE // 2).astype(np.float32)
    theirs = load_silero_vad(onnx=True)
    their_scores = theirs.audio_forward(torch.from_numpy(sound), RATE).numpy()[0]
    theirs.reset_states()
    their_segments = [
        (found["start"] / 16, found["end"] / 16) for found in get_speech_timestamps(torch.from_numpy(sound), theirs)
    ]
    stream = VoiceActivity(VoiceConfig())
    ours = segments(stream.push(sound, 0.0) + stream.flush())
    times, scores = stream.probabilities
    np.testing.assert_array_equal(scores, their_scores)
    np.testing.assert_allclose(times[:3], [0.0, 32.0, 64.0])
    assert ours == their_segments == detect_speech(sound)


@pytest.mark.parametrize("backend", ["silero", "webrtc"])
def test_detectors_find_voiced_sound_and_not_silence(backend):
    config = VoiceConfig(backend=backend)
    found = detect_speech(speech_in_silence(), RATE, config)
    assert len(found) == 1
    start, end = found[0]
    assert 900 <= start <= 1050 and 2950 <= end <= 3150  # the sound is at 1000–3000 ms
    assert detect_speech(np.zeros(3 * RATE, dtype=np.float32), RATE, config) == []
    quiet_noise = (0.01 * np.random.default_rng(1).standard_normal(3 * RATE)).astype(np.float32)  # −40 dBFS
    assert detect_speech(quiet_noise, RATE, config) == []


@pytest.mark.parametrize("backend", ["silero", "webrtc"])
def test_detectors_find_the_synthetic_corpus_utterances(backend):
    """The corpus's formant speech in its reverberant room with the fan's noise, as the NAO's four
    microphones hear it: each utterance found once, from its start (± 80 ms) to its end and reverberation."""
    from addressee.data.synthetic.scene import make_scene
    from addressee.data.synthetic.sound import slot_sound

    spoken = [(0, 0, 1000.0, 2600.0), (1, 1, 3000.0, 5200.0), (2, 0, 6000.0, 7000.0)]
    sound = slot_sound((0, 1, 2), make_scene(np.random.default_rng(0), "slot").speakers, spoken, 8000.0)
    found = detect_speech(sound.samples.mean(axis=0), sound.rate, VoiceConfig(backend=backend))
    assert len(found) == len(spoken)
    for (start, end), (_, _, true_start, true_end) in zip(found, spoken, strict=True):
        assert abs(start - true_start) <= 80 and -50 <= end - true_end <= 300


def test_loud_noise_fools_webrtc_not_silero():
    """WebRTC's VAD is an energy detector: loud white noise is speech to it; Silero hears none."""
    noise = (0.1 * np.random.default_rng(2).standard_normal(3 * RATE)).astype(np.float32)
    assert detect_speech(noise, RATE, VoiceConfig(backend="webrtc")) == [(0.0, 3000.0)]
    stream = VoiceActivity(VoiceConfig())
    assert stream.push(noise, 0.0) + stream.flush() == []
    assert stream.probabilities[1].max() < 0.3


def test_real_detectors_stream_as_they_read_offline():
    sound = speech_in_silence()
    for backend in ("silero", "webrtc"):
        whole = VoiceActivity(VoiceConfig(backend=backend))
        expected = whole.push(sound, 0.0) + whole.flush()
        stream, events = VoiceActivity(VoiceConfig(backend=backend)), []
        for begin in range(0, sound.size, 160):
            events += stream.push(sound[begin : begin + 160], begin / 16)
        events += stream.flush()
        assert events == expected and len(events) == 2
        np.testing.assert_array_equal(stream.probabilities[1], whole.probabilities[1])
        assert stream.seconds > 0


def test_silero_state_starts_afresh_for_each_stream():
    model = SileroVAD()
    frames = vowels(0.5)[: 10 * FRAME].reshape(-1, FRAME)
    first = [model(frame) for frame in frames]
    assert first != [model(frame) for frame in frames]  # the state carries on...
    model.reset()
    assert [model(frame) for frame in frames] == first  # ...until reset


def test_detect_speech_resamples_its_input():
    sound = speech_in_silence()
    at_48k = resample_poly(sound.astype(np.float64), 3, 1).astype(np.float32)
    found = detect_speech(at_48k, 48000, VoiceConfig(backend="webrtc"))
    assert len(found) == 1 and abs(found[0][0] - detect_speech(sound, RATE, VoiceConfig(backend="webrtc"))[0][0]) <= 30
    with pytest.raises(ValueError, match="mono"):
        detect_speech(np.zeros((2, RATE), dtype=np.float32))


# --- reading audio ------------------------------------------------------------------------------------------


def tones(rate: int, seconds: float) -> np.ndarray:
    """Two channels: 440 Hz at half scale, 1 kHz at a quarter, and a click at 0.25 s on both."""
    t = np.arange(int(rate * seconds)) / rate
    out = np.stack([0.5 * np.sin(2 * np.pi * 440 * t), 0.25 * np.sin(2 * np.pi * 1000 * t)])
    out[:, int(0.25 * rate)] = 0.9
    return out


def write_video(path, audio: np.ndarray | None, rate: int = 48000, codec: str = "pcm_s16le") -> None:
    """Five 32×32 MPEG-4 frames at 10 fps, and `audio` [2, n] as a stereo track if given."""
    with av.open(str(path), "w") as out:
        video = out.add_stream("mpeg4", rate=10)
        video.width, video.height, video.pix_fmt = 32, 32, "yuv420p"
        track = out.add_stream(codec, rate=rate, layout="stereo") if audio is not None else None
        assert track is None or isinstance(track, av.audio.stream.AudioStream)
        for k in range(5):
            image = np.full((32, 32, 3), 40 * k, dtype=np.uint8)
            for packet in video.encode(av.VideoFrame.from_ndarray(image, format="rgb24")):
                out.mux(packet)
        if track is not None and audio is not None:
            for begin in range(0, audio.shape[1], 1024):
                piece = audio[:, begin : begin + 1024]
                if codec.startswith("pcm"):
                    pcm = (np.clip(piece, -1, 1) * 32767).astype(np.int16).T.reshape(1, -1)
                    frame = av.AudioFrame.from_ndarray(np.ascontiguousarray(pcm), format="s16", layout="stereo")
                else:
                    frame = av.AudioFrame.from_ndarray(piece.astype(np.float32), format="fltp", layout="stereo")
                frame.sample_rate, frame.pts = rate, begin
                for packet in track.encode(frame):
                    out.mux(packet)
            for packet in track.encode(None):
                out.mux(packet)
        for packet in video.encode(None):
            out.mux(packet)


def peak_hz(channel: np.ndarray, rate: int) -> float:
    spectrum = np.abs(np.fft.rfft(channel * np.hanning(channel.size)))
    return float(np.fft.rfftfreq(channel.size, 1 / rate)[spectrum.argmax()])


def test_read_audio_resamples_a_48k_stereo_wav(tmp_path):
    written = tones(48000, 1.0)
    pcm = (written * 32767).astype(np.int16)
    scipy.io.wavfile.write(tmp_path / "two.wav", 48000, pcm.T)
    audio = read_audio(tmp_path / "two.wav")
    assert audio.samples.dtype == np.float32 and audio.samples.shape == (2, RATE)
    assert audio.rate == RATE and audio.duration_ms == 1000.0 and audio.channels == 2
    np.testing.assert_allclose(audio.samples, resample_poly(pcm / 32768.0, 1, 3, axis=1), atol=1e-7)
    quiet = audio.samples.copy()
    quiet[:, 4000 - 20 : 4000 + 20] = 0  # the click
    assert peak_hz(quiet[0], RATE) == pytest.approx(440, abs=2) and peak_hz(quiet[1], RATE) == pytest.approx(
        1000, abs=2
    )
    assert np.abs(quiet[0]).max() == pytest.approx(0.5, abs=0.01) and np.abs(quiet[1]).max() == pytest.approx(
        0.25, abs=0.01
    )
    assert int(np.argmax(audio.samples[1] - quiet[1])) == 4000  # zero-phase: the click keeps its time
    np.testing.assert_allclose(audio.mono(), audio.samples.mean(axis=0), atol=1e-7)
    assert read_audio(tmp_path / "two.wav", rate=48000).samples.shape == (2, 48000)
    assert has_audio(tmp_path / "two.wav")


@pytest.mark.parametrize("suffix", ["avi", "mkv"])
def test_read_audio_from_a_video(tmp_path, suffix):
    path = tmp_path / f"clip.{suffix}"
    written = tones(48000, 0.5)
    write_video(path, written)
    assert has_audio(path)
    audio = read_audio(path)
    assert audio.samples.shape == (2, RATE // 2) and audio.start_ms == 0.0
    expected = resample((np.clip(written, -1, 1) * 32767).astype(np.int16) / 32768.0, 48000, RATE)
    np.testing.assert_allclose(audio.samples, expected, atol=1e-6)


def test_read_audio_decodes_compressed_sound(tmp_path):
    write_video(tmp_path / "clip.mp4", tones(48000, 0.5), codec="aac")
    audio = read_audio(tmp_path / "clip.mp4")
    assert audio.channels == 2 and 7900 <= audio.samples.shape[1] <= 8300  # the encoder's padding
    assert peak_hz(audio.samples[0, 2000:], RATE) == pytest.approx(440, abs=3)


def test_chunks_put_end_to_end_are_read_audio(tmp_path):
    scipy.io.wavfile.write(tmp_path / "44k.wav", 44100, (tones(44100, 0.7) * 32767).astype(np.int16).T)
    whole = read_audio(tmp_path / "44k.wav").samples
    for chunk_ms in (10, 1000):
        chunks = list(AudioChunks(tmp_path / "44k.wav", chunk_ms))
        assert all(piece.shape[0] == 2 and piece.dtype == np.float32 for piece, _ in chunks)
        assert [time_ms for _, time_ms in chunks] == [chunk_ms * k for k in range(len(chunks))]
        assert all(piece.shape[1] == chunk_ms * 16 for piece, _ in chunks[:-1])
        np.testing.assert_allclose(np.concatenate([piece for piece, _ in chunks], axis=1), whole, atol=1e-7)
    write_video(tmp_path / "clip.avi", tones(48000, 0.5))
    pieces = [piece for piece, _ in AudioChunks(tmp_path / "clip.avi", 30)]
    np.testing.assert_allclose(np.concatenate(pieces, axis=1), read_audio(tmp_path / "clip.avi").samples, atol=1e-7)


def test_bad_files_are_one_line_naming_the_file(tmp_path):
    write_video(tmp_path / "silent.avi", None)
    (tmp_path / "noise.mp4").write_bytes(np.random.default_rng(0).bytes(5000))
    write_video(tmp_path / "damaged.mkv", tones(48000, 2.0), codec="aac")
    data = bytearray((tmp_path / "damaged.mkv").read_bytes())
    third = len(data) // 3
    data[third : 2 * third] = np.random.default_rng(0).bytes(third)  # garbage inside the sound's packets
    (tmp_path / "damaged.mkv").write_bytes(bytes(data))

    assert not has_audio(tmp_path / "silent.avi")
    cases = [
        ("missing.wav", "audio file is missing"),
        ("silent.avi", "has no audio stream"),
        ("noise.mp4", "is not a readable audio or video file"),
        ("damaged.mkv", "has an unreadable audio stream"),
    ]
    for name, says in cases:
        with pytest.raises(AddresseeError) as caught:
            read_audio(tmp_path / name)
        assert caught.value.where == str(tmp_path / name) and says in caught.value.problem
        assert "\n" not in str(caught.value)
    for name in ("missing.wav", "silent.avi", "noise.mp4"):
        with pytest.raises(AddresseeError):
            AudioChunks(tmp_path / name)
    with pytest.raises(AddresseeError, match="is missing"):
        has_audio(tmp_path / "missing.wav")
