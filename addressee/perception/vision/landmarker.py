"""Several people in one pass: MediaPipe Tasks' PoseLandmarker (`pose.mediapipe.finder=landmarker`) on the
BlazePose models that ship inside the MediaPipe wheel, so that it loads offline.

The legacy `solutions.pose` (blazepose.py's `BlazePose`) finds one person per call; the Tasks API's
PoseLandmarker finds up to `num_poses` and, in its video mode, tracks them: the person detector runs
only when a tracked person is lost, the landmark model on each tracked person's region otherwise.
Its model is a bundle (`.task`) of the two networks with their input metadata. The wheel carries the
networks (modules/pose_detection, modules/pose_landmark) without that metadata, so the bundle is made
once into the cache folder, the networks' inputs described as MediaPipe's own graphs feed them (the
detector's pixels in [-1, 1], the landmark model's in [0, 1]), and checked by its SHA-256 after.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from addressee.errors import AddresseeError
from addressee.files import atomic_write_bytes
from addressee.perception.vision.mediapipe import quiet_protobuf

#: The wheel's networks, as the bundle names them (MediaPipe's own pose_landmarker_full.task does too).
NETWORKS = {
    "pose_detector.tflite": ("pose_detection", "pose_detection.tflite", 127.5, 127.5),  # pixels → [-1, 1]
    "pose_landmarks_detector.tflite": ("pose_landmark", "pose_landmark_full.tflite", 0.0, 255.0),  # → [0, 1]
}
#: The landmark network's outputs (landmarks, presence, segmentation, heatmap, world landmarks).
LANDMARK_OUTPUTS, DETECTOR_OUTPUTS = 5, 2


def _modules() -> Path:
    try:
        import mediapipe
    except ImportError:
        raise AddresseeError(
            "pose.mediapipe.finder", "is 'landmarker' but MediaPipe is not installed; run `make mediapipe`"
        ) from None
    return Path(mediapipe.__file__).parent / "modules"


def _described(network: Path, mean: float, std: float, outputs: int) -> bytes:
    """The network with the input metadata the Tasks API reads (normalisation: (pixel − mean) / std)."""
    from mediapipe.tasks.python.metadata.metadata_writers import metadata_writer

    writer = metadata_writer.MetadataWriter.create(bytearray(network.read_bytes()))
    writer.add_general_info(network.stem, "BlazePose network of the MediaPipe wheel")
    writer.add_image_input(norm_mean=[mean] * 3, norm_std=[std] * 3)
    for k in range(outputs):
        writer.add_feature_output(name=f"output_{k}")
    model, _ = writer.populate()
    return bytes(model)


def bundle(cache: Path) -> Path:
    """The PoseLandmarker bundle made from the wheel's networks, in `cache` (made on first use; a bundle
    whose recorded SHA-256 does not match is made again)."""
    modules = _modules()
    sources = {name: modules / folder / file for name, (folder, file, _, _) in NETWORKS.items()}
    missing = [str(p) for p in sources.values() if not p.is_file()]
    if missing:
        raise AddresseeError(missing[0], "is missing from the MediaPipe wheel (make mediapipe installs 0.10.14)")
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in sources.values())).hexdigest()[:16]
    path = cache / f"pose_landmarker_full-{digest}.task"
    check = path.with_suffix(".sha256")
    if path.is_file() and check.is_file() and hashlib.sha256(path.read_bytes()).hexdigest() == check.read_text():
        return path
    from mediapipe.tasks.python.metadata.metadata_writers import model_asset_bundle_utils

    outputs = {"pose_detector.tflite": DETECTOR_OUTPUTS, "pose_landmarks_detector.tflite": LANDMARK_OUTPUTS}
    described = {
        name: _described(sources[name], mean, std, outputs[name]) for name, (_, _, mean, std) in NETWORKS.items()
    }
    cache.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    model_asset_bundle_utils.create_model_asset_bundle(described, str(tmp))
    tmp.replace(path)
    atomic_write_bytes(check, hashlib.sha256(path.read_bytes()).hexdigest().encode())
    return path


class MultiPoseLandmarker:
    """An RGB frame → the landmarks [33, 4] (x, y normalised, z, visibility) of every person found, up to
    `max_people`, tracked from frame to frame (the Tasks API's video mode).

    Frames must come in time order: `time_ms` (the frame's time in its video) or, when None, the previous
    frame's + `frame_ms`. The same time again gives the same answer; an earlier one starts tracking
    afresh (a new video, or a preprocessing pass that goes back)."""

    def __init__(self, cache: Path, max_people: int = 4, min_detection_confidence: float = 0.5, frame_ms: float = 80.0):
        self.path = bundle(cache)
        self.max_people, self.min_detection_confidence, self.frame_ms = max_people, min_detection_confidence, frame_ms
        self.last_ms: float | None = None
        self.last: list[np.ndarray] = []
        self.landmarker = self._open()

    def _open(self):
        quiet_protobuf()
        from mediapipe.tasks.python import vision
        from mediapipe.tasks.python.core.base_options import BaseOptions

        options = vision.PoseLandmarkerOptions(
            base_options=BaseOptions(model_asset_path=str(self.path)),
            running_mode=vision.RunningMode.VIDEO,
            num_poses=self.max_people,
            min_pose_detection_confidence=self.min_detection_confidence,
            min_pose_presence_confidence=self.min_detection_confidence,
            min_tracking_confidence=self.min_detection_confidence,
        )
        return vision.PoseLandmarker.create_from_options(options)

    def __call__(self, image_rgb: np.ndarray, time_ms: float | None = None) -> list[np.ndarray]:
        import mediapipe as mp

        if time_ms is None:
            time_ms = 0.0 if self.last_ms is None else self.last_ms + self.frame_ms
        if self.last_ms is not None and int(time_ms) == int(self.last_ms):
            return self.last
        if self.last_ms is not None and time_ms < self.last_ms:
            self.landmarker.close()
            self.landmarker = self._open()
        image = mp.Image(image_format=mp.ImageFormat.SRGB, data=np.ascontiguousarray(image_rgb))
        result = self.landmarker.detect_for_video(image, int(time_ms))
        self.last_ms = time_ms
        self.last = [
            np.array([[p.x, p.y, p.z, p.visibility] for p in person], dtype=np.float32)
            for person in result.pose_landmarks
        ]
        return self.last

    def close(self) -> None:
        self.landmarker.close()
