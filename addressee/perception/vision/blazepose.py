"""MediaPipe Pose's legacy solution (`solutions.pose`) on single images: one person per call, the
detector of mediapipe.py's passes finder (`pose.mediapipe.finder=passes`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from addressee.errors import AddresseeError
from addressee.perception.vision.mediapipe import quiet_protobuf

#: Landmark model file per `model_complexity`; the wheel carries only "full" (MediaPipe downloads the others).
MODEL_FILES = {0: "pose_landmark_lite.tflite", 1: "pose_landmark_full.tflite", 2: "pose_landmark_heavy.tflite"}


def _pose_solution():
    """MediaPipe's legacy `solutions.pose` module, or the one-line error that says how to install it."""
    try:
        from mediapipe.python.solutions import pose
    except ImportError:
        raise AddresseeError(
            "pose.source",
            "is 'mediapipe' but MediaPipe is not installed; run `make mediapipe` (MediaPipe 0.10.14 without "
            "opencv-contrib-python, see docs/preprocessing.md)",
        ) from None
    return pose


class BlazePose:
    """MediaPipe Pose on single images (`static_image_mode`: every frame detected afresh, no tracking
    between passes): the real `Detector`."""

    def __init__(self, model_complexity: int = 1, min_detection_confidence: float = 0.5):
        solution = _pose_solution()
        if model_complexity not in MODEL_FILES:
            raise AddresseeError("pose.mediapipe.model_complexity", f"is {model_complexity!r}; expected 0, 1 or 2")
        model = Path(solution.__file__).parents[2] / "modules" / "pose_landmark" / MODEL_FILES[model_complexity]
        if not model.is_file():  # MediaPipe would try to download it (a traceback offline)
            raise AddresseeError(
                "pose.mediapipe.model_complexity",
                f"is {model_complexity} but its model {model.name} is not installed (the wheel carries only "
                f"model_complexity=1); use 1 or put the file in {model.parent}",
            )
        quiet_protobuf()
        self.pose = solution.Pose(
            static_image_mode=True,
            model_complexity=model_complexity,
            enable_segmentation=False,
            min_detection_confidence=min_detection_confidence,
        )

    def __call__(self, image_rgb: np.ndarray) -> np.ndarray | None:
        result = self.pose.process(image_rgb)
        if result.pose_landmarks is None:
            return None
        return np.array([[p.x, p.y, p.z, p.visibility] for p in result.pose_landmarks.landmark], dtype=np.float32)

    def close(self) -> None:
        self.pose.close()
