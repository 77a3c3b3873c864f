"""Direction of arrival (addressee.perception.audio.direction) and the people's bearings
(addressee.perception.who_speaks.bearings): sources simulated in a pyroomacoustics room at known
azimuths must be found there by both methods, with the nao and stereo arrays, anechoic and reverberant; the
sign convention (a source on the robot's left, the image-left person, has a positive azimuth) is this file's."""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest

from addressee.errors import AddresseeError
from addressee.perception.audio.direction import DirectionFinder, angle_between
from addressee.perception.audio.microphones import NAO_CAMERA_HFOV, bearing_deg, column_px, mic_array
from addressee.perception.who_speaks.bearings import bearings, person_bearing, side_of

RATE = 16000
ROOM = [6.0, 5.0, 3.0]
#: The robot's camera in the room, its x axis along the room's x.
CAMERA = np.array([2.0, 2.3, 1.2])
AZIMUTHS = (-30.0, -10.0, 15.0, 30.0)
#: Tolerances (degrees; the largest errors seen are 3.6 and 8.9): the reverberant room pulls the estimates
#: toward 0, its floor and ceiling echoes arriving from above and below the horizontal search.
TOLERANCE = {"anechoic": 5.0, "reverberant": 12.0}


def speech_like(seconds: float, seed: int) -> np.ndarray:
    """A voiced sound: 30 harmonics of a gliding 120 Hz pitch, in syllables about 3.5 per second."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * RATE)) / RATE
    pitch = 120.0 + 30.0 * np.sin(2 * np.pi * 0.7 * t + rng.uniform(0, 2 * np.pi))
    phase = 2 * np.pi * np.cumsum(pitch) / RATE
    voiced = sum(np.sin(k * phase) / k for k in range(1, 31))
    syllables = np.clip(np.sin(2 * np.pi * 3.5 * t + rng.uniform(0, 2 * np.pi)), 0.0, None) ** 0.5
    return syllables * (voiced + 0.05 * rng.standard_normal(len(t)))


@cache
def recording(preset: str, azimuth_deg: float, room: str, sound: str = "speech", above: float = 0.3) -> np.ndarray:
    """The `preset` array's channels [M, n] for a second of `sound` at `azimuth_deg`, 1.8 m away and `above`
    metres above the camera, in an anechoic room or one with RT60 0.3 s, with independent noise 20 dB below
    the signal."""
    import pyroomacoustics as pra  # here: every worker collects every file, and this import takes ~1 s

    seed = int(azimuth_deg * 10) % 1000
    source = speech_like(1.0, seed) if sound == "speech" else np.random.default_rng(seed).standard_normal(RATE)
    if room == "anechoic":
        shoebox = pra.ShoeBox(ROOM, fs=RATE, max_order=0)
    else:
        absorption, order = pra.inverse_sabine(0.3, ROOM)
        shoebox = pra.ShoeBox(ROOM, fs=RATE, materials=pra.Material(absorption), max_order=min(order, 10))
    a = math.radians(azimuth_deg)
    shoebox.add_source(CAMERA + [1.8 * math.cos(a), 1.8 * math.sin(a), above], signal=source)
    shoebox.add_microphone_array(CAMERA[:, None] + mic_array(preset).positions)
    shoebox.simulate()
    heard = shoebox.mic_array.signals[:, : len(source)]
    noise = np.random.default_rng(seed + 1).standard_normal(heard.shape)
    heard = heard + noise * math.sqrt((heard**2).mean() / 10 ** (20.0 / 10))
    return (0.5 * heard / np.abs(heard).max()).astype(np.float32)


@cache
def finder(preset: str, method: str) -> DirectionFinder:
    return DirectionFinder(mic_array(preset), rate=RATE, method=method)


@pytest.mark.parametrize("method", ["srp", "gcc-phat"])
@pytest.mark.parametrize("preset", ["nao", "stereo"])
@pytest.mark.parametrize("room", ["anechoic", "reverberant"])
def test_speech_found_at_its_azimuth(room, preset, method):
    found = [finder(preset, method).azimuth(recording(preset, azimuth, room)) for azimuth in AZIMUTHS]
    errors = [abs(estimate - azimuth) for (estimate, _), azimuth in zip(found, AZIMUTHS, strict=True)]
    assert max(errors) < TOLERANCE[room], (room, preset, method, found)
    assert all(0.1 < strength <= 1.0 for _, strength in found), found
    # the sign convention: a source on the robot's left (+y) has a positive azimuth
    assert [math.copysign(1, estimate) for estimate, _ in found] == [-1, -1, 1, 1]


@pytest.mark.parametrize("method", ["srp", "gcc-phat"])
def test_noise_at_the_cameras_height_anechoic_is_found_within_two_degrees(method):
    # at the camera's height: a source above or below it shifts the nao's estimate by a few degrees, since
    # its front and rear microphones are 5 cm apart in height and the search is horizontal
    for azimuth in (-45.0, 0.0, 40.0):
        estimate, strength = finder("nao", method).azimuth(recording("nao", azimuth, "anechoic", "noise", 0.0))
        assert abs(estimate - azimuth) < 2.0 and strength > 0.9, (azimuth, estimate, strength)


@pytest.mark.parametrize("method", ["srp", "gcc-phat"])
def test_the_nao_array_tells_front_from_back_and_a_pair_searches_the_front(method):
    assert finder("stereo", method).grid_deg[[0, -1]].tolist() == [-90.0, 90.0]
    assert len(finder("nao", method).grid_deg) == 360
    estimate, _ = finder("nao", method).azimuth(recording("nao", 150.0, "anechoic"))
    assert angle_between(estimate, 150.0) < 5.0
    # the stereo pair hears the source behind it as its mirror image in front: 180° − 150° = 30°
    estimate, _ = finder("stereo", method).azimuth(recording("stereo", 150.0, "anechoic"))
    assert abs(estimate - 30.0) < 5.0


@pytest.mark.parametrize("method", ["srp", "gcc-phat"])
def test_strength_is_high_for_one_source_and_low_for_independent_noise(method):
    _, one_source = finder("nao", method).azimuth(recording("nao", 15.0, "anechoic", "noise"))
    hiss = np.random.default_rng(3).standard_normal((4, RATE)).astype(np.float32) * 0.1
    _, no_source = finder("nao", method).azimuth(hiss)
    assert one_source > 0.8 and no_source < 0.05, (one_source, no_source)


def test_spectrum_peaks_where_azimuth_says():
    grid, power = finder("nao", "srp").spectrum(recording("nao", -30.0, "anechoic"))
    assert grid.shape == power.shape == (360,)
    assert abs(grid[np.argmax(power)] - finder("nao", "srp").azimuth(recording("nao", -30.0, "anechoic"))[0]) <= 1.0


def test_silence_has_no_direction():
    assert finder("nao", "srp").spectrum(np.zeros((4, 4000)))[1].max() == 0.0
    for method in ("srp", "gcc-phat"):
        estimate, strength = finder("nao", method).azimuth(np.zeros((4, 4000), dtype=np.float32))
        assert math.isnan(estimate) and strength == 0.0
        assert side_of(estimate, {"left": 10.0, "right": -10.0}) == (None, 0.0)


def test_an_oblique_pair_searches_the_half_plane_in_front_of_its_line():
    turn = math.radians(30.0)  # the pair's line at azimuth 60°: its broadside at −30°
    pair = mic_array(
        [[0.075 * math.sin(turn), -0.075 * math.sin(turn)], [0.075 * math.cos(turn), -0.075 * math.cos(turn)]]
    )
    assert DirectionFinder(pair).grid_deg[[0, -1]].tolist() == [-120.0, 60.0]


@pytest.mark.parametrize(
    ("make", "words"),
    [
        (lambda: finder("nao", "srp").azimuth(np.zeros((2, 1000)), source="clip.wav"), "clip.wav: has 2 audio channel"),
        (lambda: finder("nao", "srp").azimuth(np.zeros((1, 1000)), source="clip.wav"), "clip.wav: is mono"),
        (lambda: finder("stereo", "gcc-phat").azimuth(np.zeros(1000)), "expected [channels, samples]"),
        (lambda: finder("stereo", "srp").azimuth(np.full((2, 1000), np.nan)), "not finite"),
        (lambda: mic_array([[0.0, 0.001], [0.05, 0.05], [0.0, 0.0]]), "1.0 mm apart"),
        (lambda: mic_array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.1]]), "stacked vertically"),
        (lambda: mic_array([["a", "b"], [0, 1], [0, 0]]), "not a list of microphone positions"),
        (lambda: mic_array("pepper"), "expected a preset"),
        (lambda: mic_array([[0.0, 0.0, 0.0]]), "fewer than two microphones"),
        (lambda: DirectionFinder(mic_array([[0.05, -0.05], [0.0, 0.0]])), "cannot tell the people on the left"),
        (lambda: DirectionFinder(mic_array("nao"), method="music"), "speech.direction.method: is 'music'"),
        (lambda: DirectionFinder(mic_array("nao"), freq_range=(300.0, 9000.0)), "speech.direction.freq_range"),
        (lambda: DirectionFinder(mic_array("nao"), nfft=511), "speech.direction.nfft"),
    ],
)
def test_wrong_input_refused_in_one_line(make, words):
    with pytest.raises(AddresseeError) as caught:
        make()
    assert words in str(caught.value) and "\n" not in str(caught.value)


def test_bearing_and_column_are_inverse():
    width = 640
    assert bearing_deg((width - 1) / 2, width, NAO_CAMERA_HFOV) == 0.0
    assert bearing_deg(0.0, width, NAO_CAMERA_HFOV) == pytest.approx(NAO_CAMERA_HFOV / 2, abs=0.1)  # left edge: +
    for azimuth in (-30.0, -12.5, 0.0, 7.0, 29.0):
        assert bearing_deg(column_px(azimuth, width, NAO_CAMERA_HFOV), width, NAO_CAMERA_HFOV) == pytest.approx(azimuth)
    for column in (0.0, 100.0, 319.5, 600.0):
        assert column_px(bearing_deg(column, width, NAO_CAMERA_HFOV), width, NAO_CAMERA_HFOV) == pytest.approx(column)


def pose_at(x: float, points=(0, 1, 2, 5)) -> np.ndarray:
    """A pose [18, 3] with `points` detected; the nose at x, the neck at x + 4, the shoulders at x ± 30 + 10."""
    pose = np.zeros((18, 3), dtype=np.float32)
    for k, dx in ((0, 0.0), (1, 4.0), (2, -20.0), (5, 40.0)):
        if k in points:
            pose[k] = (x + dx, 200.0, 0.8)
    return pose


def test_person_bearing_falls_back_from_nose_to_neck_to_shoulders():
    width = 640
    at = lambda column: bearing_deg(column, width, NAO_CAMERA_HFOV)  # noqa: E731
    assert person_bearing(pose_at(100.0), width, NAO_CAMERA_HFOV) == pytest.approx(at(100.0))
    assert person_bearing(pose_at(100.0, (1, 2, 5)), width, NAO_CAMERA_HFOV) == pytest.approx(at(104.0))
    assert person_bearing(pose_at(100.0, (2, 5)), width, NAO_CAMERA_HFOV) == pytest.approx(at(110.0))
    assert person_bearing(pose_at(100.0, (5,)), width, NAO_CAMERA_HFOV) == pytest.approx(at(140.0))
    assert person_bearing(pose_at(100.0, ()), width, NAO_CAMERA_HFOV) is None
    elsewhere = pose_at(100.0, ())
    elsewhere[10] = (300.0, 400.0, 0.9)  # a knee says nothing of where the mouth is
    assert person_bearing(elsewhere, width, NAO_CAMERA_HFOV) is None


def test_side_of_nearest_person_and_margin():
    assert side_of(12.0, {"left": 15.0, "right": -15.0}) == ("left", pytest.approx(24.0))
    assert side_of(-40.0, {"left": 15.0, "right": -15.0}) == ("right", pytest.approx(30.0))
    assert side_of(3.0, {"right": -15.0}) == ("right", math.inf)
    assert side_of(3.0, {}) == (None, 0.0)
    assert side_of(-179.0, {"left": 170.0, "right": -100.0}) == ("left", pytest.approx(79.0 - 11.0))  # wraps


@pytest.mark.parametrize("method", ["srp", "gcc-phat"])
@pytest.mark.parametrize("preset", ["nao", "stereo"])
@pytest.mark.parametrize("room", ["anechoic", "reverberant"])
def test_the_speaker_is_told_from_the_people_in_the_image(room, preset, method):
    width = 640
    left = pose_at(column_px(15.0, width, NAO_CAMERA_HFOV))
    right = pose_at(column_px(-15.0, width, NAO_CAMERA_HFOV))
    assert left[0, 0] < width / 2 < right[0, 0]  # the image-left person has the positive azimuth
    seen = bearings([right, left], width, NAO_CAMERA_HFOV)  # detection order is not left to right
    assert seen == {"left": pytest.approx(15.0), "right": pytest.approx(-15.0)}
    for azimuth, side in ((15.0, "left"), (-15.0, "right")):
        estimate, _ = finder(preset, method).azimuth(recording(preset, azimuth, room))
        found, margin = side_of(estimate, seen)
        assert found == side and margin > 5.0, (azimuth, estimate, margin)


def test_bearings_need_both_people():
    assert bearings([pose_at(100.0)], 640, NAO_CAMERA_HFOV) == {}
    nobody_there = pose_at(500.0, ())
    nobody_there[10] = (500.0, 400.0, 0.9)
    assert bearings([pose_at(100.0), nobody_there], 640, NAO_CAMERA_HFOV) == {
        "left": pytest.approx(bearing_deg(100.0, 640, NAO_CAMERA_HFOV))
    }
