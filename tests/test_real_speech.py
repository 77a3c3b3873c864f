"""Voice activity on real speech (addressee/evaluation/real_speech.py, docs/speakers.md#real-speech):
pyannote-audio's 30 s two-person sample against its reference annotation, within the 5 % detection error
target. The sample comes from pyannote.audio's wheel on PyPI (`make speech-sample`, which `make test` runs
first, so CI never skips these); without it the scoring tests skip with one line."""

from __future__ import annotations

import pytest

from addressee.evaluation import real_speech
from addressee.evaluation.real_speech import FILES, MEDIA_DIR, fetch_sample, read_rttm, speech_regions
from addressee.evaluation.speech_scores import boundary_errors, detection_error
from addressee.files import first_missing
from addressee.perception.audio.track import RATE, read_audio
from addressee.perception.audio.voice import VoiceConfig, detect_speech

TARGET = 0.05


@pytest.fixture(scope="module")
def sample():
    missing = first_missing(MEDIA_DIR, FILES)
    if missing is not None:
        pytest.skip(f"{missing} is missing or not the expected file: `make speech-sample` fetches it")
    turns = read_rttm(MEDIA_DIR / "sample.rttm")
    return read_audio(MEDIA_DIR / "sample.wav").mono(), turns


def test_the_reference_annotation_is_read_as_ten_turns_of_two_speakers_in_four_regions(sample):
    _, turns = sample
    assert len(turns) == 10
    assert len({speaker for speaker, _, _ in turns}) == 2
    regions = speech_regions(turns)
    assert len(regions) == 4
    assert all(end > start for start, end in regions)
    assert all(a[1] < b[0] for a, b in zip(regions, regions[1:], strict=False))


@pytest.mark.parametrize("backend", ["silero", "webrtc"])
def test_voice_activity_on_real_speech_is_within_five_percent_detection_error(sample, backend):
    samples, turns = sample
    reference = speech_regions(turns)
    found = detect_speech(samples, RATE, VoiceConfig(backend=backend))
    error = detection_error(reference, found)
    assert error["detection_error_rate"] <= TARGET, error
    assert boundary_errors(reference, found)["matched"] == 1.0  # every speech region found


def test_rttm_speaker_lines_are_read_in_ms_and_a_broken_one_is_named(tmp_path):
    good = tmp_path / "a.rttm"
    good.write_text("SPEAKER a 1 0.5 1.25 <NA> <NA> anna <NA> <NA>\n\nSPEAKER a 1 2.0 0.5 <NA> <NA> ben <NA> <NA>\n")
    assert read_rttm(good) == [("anna", 500.0, 1750.0), ("ben", 2000.0, 2500.0)]
    assert speech_regions([("a", 0.0, 10.0), ("b", 5.0, 20.0), ("a", 30.0, 40.0)]) == [(0.0, 20.0), (30.0, 40.0)]
    broken = tmp_path / "b.rttm"
    broken.write_text("SPEAKER a 1 0.5 1.25 <NA> <NA> anna\nSPEAKER a 1 zero 1.0 <NA> <NA> ben\n")
    with pytest.raises(ValueError, match=r"b\.rttm: line 2 is not an RTTM SPEAKER line"):
        read_rttm(broken)


def test_fetching_keeps_files_that_are_already_right_and_names_a_wheel_whose_file_differs(tmp_path, monkeypatch):
    folder = tmp_path / "media"
    folder.mkdir()
    for name in FILES:
        (folder / name).write_bytes(b"not the sample")

    def download(command, **_):  # pip download, standing in: a wheel whose sample files are not the expected ones
        import zipfile

        destination = command[command.index("-d") + 1]
        with zipfile.ZipFile(f"{destination}/pyannote_audio-0-py3-none-any.whl", "w") as wheel:
            for name in FILES:
                wheel.writestr(real_speech.IN_WHEEL + name, b"other bytes")
        return type("Done", (), {"returncode": 0, "stderr": ""})()

    monkeypatch.setattr(real_speech.subprocess, "run", download)
    with pytest.raises(RuntimeError, match=r"pyannote_audio-0-py3-none-any\.whl: its sample\.wav is not the expected"):
        fetch_sample(folder)
    assert all((folder / name).read_bytes() == b"not the sample" for name in FILES)  # nothing half written

    def refuse(*_, **__):
        raise AssertionError("pip must not run when the files are there")

    monkeypatch.setattr(real_speech, "first_missing", lambda *_: None)
    monkeypatch.setattr(real_speech.subprocess, "run", refuse)
    assert fetch_sample(folder) == folder
