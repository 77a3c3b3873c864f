"""Networks (encoders, fusion strategies, heads) and the LightningModule that trains them."""

from addressee.models.network import FUSIONS, HEADS, AddresseeNet, build_model, count_parameters

__all__ = ["FUSIONS", "HEADS", "AddresseeNet", "build_model", "count_parameters"]
