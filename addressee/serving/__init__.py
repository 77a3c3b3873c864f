"""Serving: a trained model on a live stream (method §13). `StreamingEstimator` takes camera frames and
who speaks, and answers per 0.8 s window as soon as it is complete; `python -m addressee.estimate` runs
it on a video or a camera. Built on the perception layer's per-frame step and the model's per-frame /
temporal split, so a stream is cut and scored exactly as the offline corpus is. A trained network is
loaded with `load_network` (addressee/models/loading.py)."""

from addressee.serving.stream import StreamingEstimator
from addressee.serving.utterance import Estimate, estimate_columns

__all__ = ["Estimate", "StreamingEstimator", "estimate_columns"]
