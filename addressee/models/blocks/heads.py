"""Classifiers: the sequence vector [B, D] → log-probabilities [B, C]."""

from __future__ import annotations

import torch
from torch import nn

from addressee.models.blocks.activations import activation


class Classifier(nn.Module):
    """[dropout] → [activation] → [Linear(D → hidden) → activation] → Linear(→ C) → LogSoftmax.

    IAE and the plain-GRU ablations: dropout 0.2, hidden 20 (or their tuned size), Tanh. XAE after its
    recurrent attention: the activation first (`activate_input`), then one Linear."""

    def __init__(
        self,
        in_features: int,
        n_classes: int,
        hidden: int | None = None,
        activation_name: str = "tanh",
        dropout: float = 0.0,
        activate_input: bool = False,
    ):
        super().__init__()
        self.dropout = nn.Dropout(dropout) if dropout else nn.Identity()
        self.input_activation = activation(activation_name) if activate_input else nn.Identity()
        self.hidden = nn.Linear(in_features, hidden) if hidden else None
        self.hidden_activation = activation(activation_name) if hidden else nn.Identity()
        self.out = nn.Linear(hidden or in_features, n_classes)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.input_activation(self.dropout(x))
        if self.hidden is not None:
            x = self.hidden_activation(self.hidden(x))
        return torch.log_softmax(self.out(x), dim=-1)
