"""Models: the 2023 network (encoders, fusion strategies, heads) and the composed follow-up models (composed.py,
blocks/), their input transforms and the LightningModule."""

from addressee.models.network import FUSIONS, HEADS, AddresseeNet, build_model, count_parameters
from addressee.models.transform import InputTransform

__all__ = ["FUSIONS", "HEADS", "AddresseeNet", "InputTransform", "build_model", "count_parameters"]
