"""Reading frames from a recorded video (OpenCV), forward or by seeking."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from addressee.errors import AddresseeError


class VideoReader:
    """Frame `k` covers [k/fps, (k+1)/fps); `index(t_ms)` is the frame shown at time t.

    Reading moves forward by grabbing, and seeks to go back or to jump more than `seek_after` frames
    ahead: OpenCV's seek backs off up to 16 frames and decodes forward from there (≈ 48 ms for FFV1,
    ≈ 8 ms for MPEG-4 here), while grabbing costs ≈ 3 ms (FFV1) or ≈ 0.3 ms (MPEG-4) a frame.
    """

    def __init__(self, path: str | Path, seek_after: int = 24):
        self.path = Path(path)
        if not self.path.is_file():
            raise AddresseeError(self.path, "video file is missing")
        self.capture = cv2.VideoCapture(str(self.path))
        self.fps = float(self.capture.get(cv2.CAP_PROP_FPS)) if self.capture.isOpened() else 0.0
        self.frame_count = int(self.capture.get(cv2.CAP_PROP_FRAME_COUNT)) if self.capture.isOpened() else 0
        self.width = int(self.capture.get(cv2.CAP_PROP_FRAME_WIDTH))
        self.height = int(self.capture.get(cv2.CAP_PROP_FRAME_HEIGHT))
        if not self.capture.isOpened() or self.fps <= 0 or self.frame_count <= 0:
            raise AddresseeError(self.path, "is not a readable video (corrupt, empty or an unknown codec)")
        self.seek_after = seek_after
        self.position = 0  # index of the next frame `read` would return
        self.frames_read = self.frames_grabbed = self.seeks = 0

    @property
    def duration_ms(self) -> float:
        return 1000.0 * self.frame_count / self.fps

    def index(self, time_ms: float) -> int:
        return int(np.floor(time_ms * self.fps / 1000.0 + 1e-6))

    def frame(self, k: int) -> np.ndarray:
        """The BGR image of frame k."""
        if not 0 <= k < self.frame_count:
            raise AddresseeError(self.path, f"has no frame {k} (it has {self.frame_count})")
        if k < self.position or k - self.position > self.seek_after:
            self.capture.set(cv2.CAP_PROP_POS_FRAMES, k)
            self.position = k
            self.seeks += 1
        while self.position < k:
            if not self.capture.grab():
                raise AddresseeError(
                    self.path, f"ends early: frame {self.position} of {self.frame_count} is unreadable"
                )
            self.position += 1
            self.frames_grabbed += 1
        ok, image = self.capture.read()
        if not ok:
            raise AddresseeError(self.path, f"frame {k} of {self.frame_count} is unreadable (a corrupt file?)")
        self.position += 1
        self.frames_read += 1
        return image

    def close(self) -> None:
        self.capture.release()
