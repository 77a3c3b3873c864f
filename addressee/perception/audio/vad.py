"""The two voice activity detectors (docs/speakers.md): one frame of float32 samples at 16 kHz → a speech
score in [0, 1]. Silero VAD is a small recurrent network (its ONNX model run with ONNX Runtime, 32 ms
frames); WebRTC's VAD is Gaussian mixtures over sub-band energies (30 ms frames, a 0/1 decision). What
turns the scores into speech is `segmenter`; `voice` runs both on a stream."""

from __future__ import annotations

from functools import lru_cache
from importlib import resources

import numpy as np

from addressee.errors import AddresseeError
from addressee.perception.audio.track import RATE

#: Each backend's frame at 16 kHz, in samples (Silero v5/v6 take 512; WebRTC 10, 20 or 30 ms).
FRAME_SAMPLES = {"silero": 512, "webrtc": 480}
#: Silero's context: the last 64 samples of the previous frame, prepended to each frame (its OnnxWrapper).
SILERO_CONTEXT = 64
#: The shape of Silero v5/v6's recurrent state (its model's "state" input and output).
SILERO_STATE = (2, 1, 128)


@lru_cache(maxsize=4)
def _silero_session(threads: int):  # one ONNX Runtime session per thread count, shared (its run is thread-safe)
    import onnxruntime

    path = resources.files("silero_vad") / "data" / "silero_vad.onnx"
    options = onnxruntime.SessionOptions()
    options.intra_op_num_threads = threads
    options.inter_op_num_threads = 1
    session = onnxruntime.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    names = sorted(node.name for node in session.get_inputs())
    if names != ["input", "sr", "state"]:
        raise AddresseeError(
            str(path), f"is not a Silero VAD v5/v6 model: its inputs are {names}, not input, state, sr"
        )
    return session


class SileroVAD:
    """Silero VAD v5/v6 as its own `OnnxWrapper` runs it, without torch: each 512-sample frame is fed with
    the previous frame's last `SILERO_CONTEXT` samples in front ("input" [1, 576]), and the recurrent
    "state" (`SILERO_STATE`) carried from frame to frame; both start at zero."""

    frame = FRAME_SAMPLES["silero"]

    def __init__(self, threads: int = 1):
        self.session = _silero_session(threads)
        self.rate = np.array(RATE, dtype=np.int64)
        self.reset()

    def reset(self) -> None:
        self.state = np.zeros(SILERO_STATE, dtype=np.float32)
        self.context = np.zeros(SILERO_CONTEXT, dtype=np.float32)

    def __call__(self, chunk: np.ndarray) -> float:
        x = np.concatenate([self.context, chunk.astype(np.float32, copy=False)])[None]
        probability, self.state = self.session.run(None, {"input": x, "state": self.state, "sr": self.rate})
        self.context = x[0, -SILERO_CONTEXT:]
        return float(probability[0, 0])


class WebRtcVAD:
    """WebRTC's VAD on 30 ms frames of int16: 1.0 for speech, 0.0 otherwise. It adapts its noise model as
    it goes, so `reset` starts a fresh one."""

    frame = FRAME_SAMPLES["webrtc"]

    def __init__(self, mode: int = 2):
        self.mode = mode
        self.reset()

    def reset(self) -> None:
        import webrtcvad

        self.vad = webrtcvad.Vad(self.mode)

    def __call__(self, chunk: np.ndarray) -> float:
        pcm = np.clip(np.round(chunk * 32768.0), -32768, 32767).astype("<i2")
        return 1.0 if self.vad.is_speech(pcm.tobytes(), RATE) else 0.0
