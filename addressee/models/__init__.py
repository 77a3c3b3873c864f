"""Models: the network (encoders, fusion strategies, heads), its input transform and the LightningModule."""

from addressee.models.network import FUSIONS, HEADS, AddresseeNet, build_model, count_parameters
from addressee.models.transform import InputTransform

__all__ = ["FUSIONS", "HEADS", "AddresseeNet", "InputTransform", "build_model", "count_parameters"]
