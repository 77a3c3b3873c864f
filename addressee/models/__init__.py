"""Models: every network one composition of five parts (network.py; the parts in blocks/, built from the
model config by assembly.py), their input transforms (transform.py, transform50.py), the LightningModule
(module.py) and the one loader (loading.py)."""

from addressee.models.assembly import build_model, build_network
from addressee.models.network import AddresseeNet, count_parameters
from addressee.models.protocol import Network

__all__ = ["AddresseeNet", "Network", "build_model", "build_network", "count_parameters"]
