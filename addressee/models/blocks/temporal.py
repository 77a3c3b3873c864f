"""Temporal parts: the T merged frame vectors [B, T, M] → one vector per sequence [B, out_features].

Each is built as `Temporal(in_features, **its YAML's params)`; `forward_with_weights` also returns the
weights over the frames [B, T] (None for a part that has none)."""

from __future__ import annotations

import math

import torch
from torch import nn

from addressee.models.blocks.activations import activation

INITIAL_STATES = ("zeros", "random")


class GRULast(nn.Module):
    """GRU(M → hidden) from a zero state; the output of the last frame (IAE, and XAE's `no_gru`)."""

    def __init__(self, in_features: int, hidden: int = 32):
        super().__init__()
        self.gru = nn.GRU(in_features, hidden, num_layers=1, batch_first=True)
        self.out_features = hidden

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        output, _ = self.gru(x)
        return output[:, -1]

    def forward_with_weights(self, x: torch.Tensor) -> tuple[torch.Tensor, None]:
        return self(x), None


class RecurrentAttention(nn.Module):
    """XAE's recurrent attention (method §14, *gru*): a query embedding of each frame (M → key_features,
    activation) runs through a GRU; its last hidden state is the query over the frames' keys
    (M → key_features); a scaled dot-product softmax over the T frames gives α [B, T], and the output is
    Σ α · value (M → value_features). α is the temporal explanation.

    `initial_state`: the GRU starts from zeros (deterministic; the paper's intent), or from N(0, 1)/100
    drawn anew on every call from torch's global generator, as the reference code does in training and
    evaluation alike. `query_embedding` / `kv_embedding` = False feed the frames to the GRU as they are /
    use them as keys and values as they are (the reference's switches; every published model sets both)."""

    def __init__(
        self,
        in_features: int,
        key_features: int = 20,
        value_features: int = 81,
        activation_name: str = "tanh",
        query_embedding: bool = True,
        kv_embedding: bool = True,
        initial_state: str = "zeros",
    ):
        super().__init__()
        if initial_state not in INITIAL_STATES:
            raise ValueError(f"unknown initial_state {initial_state!r}; expected one of {list(INITIAL_STATES)}")
        gru_in = key_features if query_embedding else in_features
        self.hidden = key_features if (query_embedding and kv_embedding) else in_features
        self.gru = nn.GRU(gru_in, self.hidden, num_layers=1, batch_first=True)
        self.query = nn.Linear(in_features, gru_in) if query_embedding else nn.Identity()
        self.value = nn.Linear(in_features, value_features) if kv_embedding else nn.Identity()
        self.key = nn.Linear(in_features, self.hidden) if kv_embedding else nn.Identity()
        self.activation = activation(activation_name)
        self.query_embedding, self.initial_state = query_embedding, initial_state
        self.out_features = value_features if kv_embedding else in_features

    def forward_with_weights(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        queries = self.query(x)
        if self.query_embedding:
            queries = self.activation(queries)
        keys, values = self.key(x), self.value(x)
        h0 = None
        if self.initial_state == "random":
            h0 = torch.randn((1, x.shape[0], self.hidden), dtype=x.dtype, device=x.device) / 100
        _, hidden = self.gru(queries, h0)
        query = hidden.transpose(0, 1)  # [B, 1, H]
        scores = query @ keys.transpose(1, 2) / math.sqrt(self.hidden)  # [B, 1, T]
        alpha = torch.softmax(scores, dim=-1)
        return (alpha @ values)[:, 0], alpha[:, 0]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.forward_with_weights(x)[0]
