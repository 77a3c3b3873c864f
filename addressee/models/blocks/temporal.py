"""Temporal parts: the T merged frame vectors [B, T, M] → one vector per sequence [B, out_features].

Each is built as `Temporal(in_features, **its YAML's params)`, `in_features` being the merge's
`out_features`; `forward_with_weights` also returns the weights over the frames [B, T] (None for a part
that has none). The 2023 ones (method §6): an LSTM's last step and a projection (`LSTMLast`), and the
late fusion's one per modality, merged after (`TwoStreamLSTM`)."""

from __future__ import annotations

import math

import torch
from torch import nn

from addressee.models.blocks.activations import activation

INITIAL_STATES = ("zeros", "random")


class LSTMLast(nn.Module):
    """LSTM(M → hidden) over the T frames, the output of the last step, then Linear(hidden → out)."""

    def __init__(self, in_features: int, hidden: int = 512, out: int = 128):
        super().__init__()
        self.lstm = nn.LSTM(in_features, hidden, num_layers=1, batch_first=True)
        self.project = nn.Linear(hidden, out)
        self.out_features = out

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # [B, T, M] → [B, out]
        output, _ = self.lstm(x)
        return self.project(output[:, -1])

    def forward_with_weights(self, x: torch.Tensor) -> tuple[torch.Tensor, None]:
        return self(x), None


class TwoStreamLSTM(nn.Module):
    """The 2023 late fusion (Exp. 1.b) after its merge `Apart`: an `LSTMLast` per modality, their outputs
    concatenated and merged by Linear(2·out → out). `in_features` is the pair (F, P)."""

    def __init__(self, in_features: tuple[int, int], face_hidden: int = 512, pose_hidden: int = 256, out: int = 128):
        super().__init__()
        face_features, pose_features = in_features
        self.face = LSTMLast(face_features, face_hidden, out)
        self.pose = LSTMLast(pose_features, pose_hidden, out)
        self.merge = nn.Linear(2 * out, out)
        self.out_features = out

    def forward(self, x: tuple[torch.Tensor, torch.Tensor]) -> torch.Tensor:
        face, pose = x
        return self.merge(torch.cat([self.face(face), self.pose(pose)], dim=-1))

    def forward_with_weights(self, x: tuple[torch.Tensor, torch.Tensor]) -> tuple[torch.Tensor, None]:
        return self(x), None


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
