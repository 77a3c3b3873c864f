"""`VideoReader`: the frame asked for, whether it is reached by reading on, grabbing, or seeking."""

import cv2
import numpy as np
import pytest

from addressee.errors import AddresseeError
from addressee.perception.vision.video import VideoReader


@pytest.fixture(scope="module", params=["FFV1", "mp4v"])
def video(request, tmp_path_factory):
    path = tmp_path_factory.mktemp("video") / f"{request.param}.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*request.param), 12.5, (64, 48))
    rng = np.random.default_rng(0)
    for k in range(120):
        image = np.full((48, 64, 3), k * 2, np.uint8)
        image[: 8 + k % 30, : 10 + k % 40] = rng.integers(0, 255, 3)  # each frame differs from its neighbours
        writer.write(image)
    writer.release()
    capture, frames = cv2.VideoCapture(str(path)), []
    while (frame := capture.read())[0]:
        frames.append(frame[1])
    return path, frames


def test_forward_backward_and_long_jumps_give_the_same_frames_as_reading_through(video):
    path, frames = video
    reader = VideoReader(path, seek_after=10)
    order = [0, 1, 5, 6, 40, 41, 3, 100, 101, 119, 60]  # on, grab, seek ahead, seek back
    for k in order:
        assert np.array_equal(reader.frame(k), frames[k]), f"frame {k}"
    assert reader.seeks == 5  # 6 → 40, 41 → 3, 3 → 100, 101 → 119, 119 → 60
    assert reader.frames_read == len(order)
    reader.close()


def test_a_frame_past_the_end_is_a_one_line_error(video):
    path, frames = video
    reader = VideoReader(path)
    with pytest.raises(AddresseeError, match=f"has no frame {len(frames)}"):
        reader.frame(len(frames))
