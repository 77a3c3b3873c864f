"""What the rest of the project relies on in a trained network: `Network`, a typing.Protocol that export,
explanations, serving and the MLflow model are written against (models/network.py's `AddresseeNet` is the
one class that implements it), and `TrainedRun`, where a loaded network came from."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import torch
from omegaconf import DictConfig
from torch import nn


@dataclass(frozen=True)
class TrainedRun:
    """Where a loaded network came from: what the caller named, the local folder and its run config."""

    source: str
    folder: Path
    cfg: DictConfig


class Network(Protocol):
    """A network of parts: per-frame encoders (None for a modality it does not use), the fusion (merge
    and temporal part: frame embeddings [B, T, F], [B, T, P] → [B, D]) and the classifier head
    ([B, D] → log-probabilities [B, C])."""

    @property
    def name(self) -> str:
        """The model in a word: the 2023 model's fusion ("intermediate") or the model ("xae")."""
        ...

    @property
    def head_name(self) -> str:
        """The labelling the head predicts (three_class, binary)."""
        ...

    @property
    def classes(self) -> tuple[str, ...]:
        """The class names, in the order of the log-probabilities."""
        ...

    @property
    def title(self) -> str:
        """E.g. "intermediate fusion, three_class head"."""
        ...

    run: TrainedRun | None  #: set by the loader (models/loading.py)

    @property
    def face_encoder(self) -> nn.Module | None:
        """Images [N, 3, S, S] → [N, F], with `out_features`; None for a model without the face."""
        ...

    @property
    def pose_encoder(self) -> nn.Module | None:
        """Poses [N, 1, 18, 3] → [N, P], with `out_features`; None for a model without the pose."""
        ...

    @property
    def fusion(self) -> nn.Module:
        """The merge, then the temporal part: frame embeddings → [B, D]."""
        ...

    @property
    def head(self) -> nn.Module:
        """The classifier head: [B, D] → log-probabilities [B, C]."""
        ...

    def __call__(self, faces: torch.Tensor | None, poses: torch.Tensor | None) -> torch.Tensor: ...

    def eval_transform(self) -> nn.Module:
        """Store tensors → this network's inputs, in evaluation mode (no augmentation)."""
        ...

    def explain(self, faces: torch.Tensor, poses: torch.Tensor) -> dict[str, Any]:
        """The forward pass with the model's own explanations (None where it has none)."""
        ...

    def eval(self) -> Any: ...

    def parameters(self, recurse: bool = True) -> Iterator[nn.Parameter]: ...

    def state_dict(self, *args: Any, **kwargs: Any) -> dict[str, Any]: ...

    def load_state_dict(self, state_dict: Mapping[str, Any], strict: bool = True, assign: bool = False) -> Any: ...
