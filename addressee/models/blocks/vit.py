"""A Vision Transformer in plain PyTorch, parameter for parameter timm's `VisionTransformer`.

    image [N, 3, 50, 50] ─ PatchEmbed ─ patches [N, 144, E] ─ [cls] + · , + pos_embed ─ tokens [N, 145, E]
        ─ Block × depth ─ LayerNorm ─ class token [N, E] ─ head ─ logits [N, C]

It is the ViT of timm (`timm.models.vision_transformer.VisionTransformer`) built with `img_size=50,
patch_size=4, in_chans=3, num_classes=C, embed_dim=E, depth=6, num_heads=6` and timm's other defaults:
MLP ratio 4, biased qkv projection, a class token, a learned position embedding that includes the class
token's position, 'token' pooling, LayerNorm eps 1e-6, exact GELU, no dropout, a final norm and a Linear
head. The state dict has timm's keys and shapes (a timm checkpoint loads as is, and ours into timm), the
forward pass computes the same function, and the initialisation follows timm's default scheme with the
same draws from the random generator: under the same seed both build the same weights.

A 4×4 patch convolution with stride 4 over 50 pixels makes a 12×12 grid (144 patches): the last two pixel
rows and columns are not seen, as in timm.
"""

from __future__ import annotations

import math
from typing import cast

import torch
import torch.nn.functional as F
from torch import nn

from addressee.models.blocks.onednn_linear import Linear, linear
from addressee.models.blocks.padded_attention import (
    class_token_attention,
    merged_heads,
    padded_available,
    pads_of,
    self_attention,
)

LAYER_NORM_EPS = 1e-6


def trunc_normal_(tensor: torch.Tensor, std: float = 0.02, a: float = -2.0, b: float = 2.0) -> torch.Tensor:
    """Fill `tensor` in place from N(0, std²) cut to [a, b] (absolute bounds, not in units of std).

    Inverse-CDF sampling: one uniform draw per element, mapped through erfinv. This is the method timm uses
    (torch's own `trunc_normal_` has since moved to rejection sampling, which draws differently), so the same
    seed gives the same values as timm's initialisation."""

    def cdf(value: float) -> float:
        return (1.0 + math.erf(value / math.sqrt(2.0))) / 2.0

    with torch.no_grad():
        low, high = cdf(a / std), cdf(b / std)
        tensor.uniform_(2 * low - 1, 2 * high - 1)
        tensor.erfinv_()
        tensor.mul_(std * math.sqrt(2.0))
        tensor.clamp_(min=a, max=b)
    return tensor


class PatchEmbed(nn.Module):
    """Image [N, in_chans, S, S] → patch embeddings [N, grid², E] by a patch×patch convolution of stride patch."""

    def __init__(self, img_size: int, patch_size: int, in_chans: int, embed_dim: int):
        super().__init__()
        self.img_size, self.patch_size = img_size, patch_size
        self.grid: int = img_size // patch_size
        self.n_patches: int = self.grid * self.grid
        self.proj = nn.Conv2d(in_chans, embed_dim, kernel_size=patch_size, stride=patch_size)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # (a size check in Python; left out while tracing, as for ONNX export, where it would be a constant)
        if not torch.jit.is_tracing() and x.shape[-2:] != (self.img_size, self.img_size):
            raise ValueError(f"expected images of {self.img_size}×{self.img_size}, got {tuple(x.shape[-2:])}")
        return self.proj(x).flatten(2).transpose(1, 2)  # [N, E, grid, grid] → [N, grid², E]


def padded_head_dim(head_dim: int) -> int:
    """The head size the attention kernel runs at: head_dim below 16 is padded with zeros to 16. Zero
    columns add nothing to q·kᵀ and give zero output columns, which are dropped, so the function is the
    same; torch's CPU flash kernel runs a 7-wide head (XAE's 42 / 6) ≈ 1.3× slower padded to 16 than not
    (its inner loops are written for vector-width heads; docs/benchmarks.md)."""
    return max(head_dim, 16)


class Attention(nn.Module):
    """Multi-head self-attention over tokens [N, T, E] → [N, T, E] (one fused qkv projection, then proj)."""

    def __init__(self, dim: int, num_heads: int):
        super().__init__()
        if dim % num_heads:
            raise ValueError(f"embed_dim {dim} is not a multiple of num_heads {num_heads}")
        self.num_heads = num_heads
        self.head_dim = dim // num_heads
        self.scale = self.head_dim**-0.5
        self.qkv = Linear(dim, 3 * dim)  # nn.Linear that trains on oneDNN's products (onednn_linear.py)
        self.proj = Linear(dim, dim)

    def _qkv(self, x: torch.Tensor, pad: int = 0) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Tokens [N, T, E] → q, k, v, each [N, heads, T, head_dim + pad] (`pad` zeros after each head's values)."""
        n, t, e = x.shape
        qkv = self.qkv(x).reshape(n, t, 3, self.num_heads, self.head_dim)
        if pad:
            qkv = F.pad(qkv, (0, pad))
        q, k, v = qkv.permute(2, 0, 3, 1, 4).unbind(0)
        return q, k, v

    def _merge(self, x: torch.Tensor) -> torch.Tensor:
        """Per-head outputs [N, heads, T, ≥ head_dim] → projected tokens [N, T, E] (a padding is dropped)."""
        return self.proj(merged_heads(x, self.head_dim))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Tokens [N, T, E] → [N, T, E], by `scaled_dot_product_attention` (the fused kernel where there is one),
        each head padded with zeros to `padded_head_dim` (see there; the scale stays head_dim^-0.5). While
        training on a CPU in fp32, the same kernel with fewer copies around it (padded_attention.py)."""
        width = padded_head_dim(self.head_dim)
        if self.training and padded_available(x):
            return self.proj(self_attention(self.qkv(x), pads_of(self), self.num_heads, width, self.scale))
        pad = width - self.head_dim
        q, k, v = self._qkv(x, pad)
        return self._merge(F.scaled_dot_product_attention(q, k, v, scale=self.scale))

    def forward_class_token(self, x: torch.Tensor) -> torch.Tensor:
        """Tokens [N, T, E] → the class token's output [N, 1, E] alone: forward(x)[:, :1], with the query
        of the class token only (keys and values of every token). What the last block needs, since only
        the class token reaches the head."""
        n, t, e = x.shape
        d, width = self.head_dim, padded_head_dim(self.head_dim)
        weight, bias = self.qkv.weight, self.qkv.bias
        product = linear if self.training else F.linear  # onednn_linear.py, as the Linear layers train
        q, kv = product(x[:, :1], weight[:e], bias[:e]), product(x, weight[e:], bias[e:])
        if self.training and padded_available(x):  # the same kernel, fewer copies (padded_attention.py)
            return self.proj(class_token_attention(q, kv, pads_of(self), self.num_heads, width, self.scale))
        pad = width - d
        q, kv = q.reshape(n, 1, self.num_heads, d), kv.reshape(n, t, 2, self.num_heads, d)
        if pad:
            q, kv = F.pad(q, (0, pad)), F.pad(kv, (0, pad))
        k, v = kv.permute(2, 0, 3, 1, 4).unbind(0)
        out = F.scaled_dot_product_attention(q.transpose(1, 2), k, v, scale=self.scale)
        return self._merge(out)

    def forward_with_attention(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Tokens [N, T, E] → ([N, T, E], attention [N, heads, T, T]), the attention computed explicitly:
        softmax(q kᵀ · head_dim^-0.5) over the keys (each row sums to 1)."""
        q, k, v = self._qkv(x)
        attn = ((q * self.scale) @ k.transpose(-2, -1)).softmax(dim=-1)
        return self._merge(attn @ v), attn


class Mlp(nn.Module):
    """Tokens [N, T, E] → Linear(E, hidden) → exact GELU → Linear(hidden, E) → [N, T, E]."""

    def __init__(self, dim: int, hidden: int):
        super().__init__()
        self.fc1 = Linear(dim, hidden)
        self.act = nn.GELU()
        self.fc2 = Linear(hidden, dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc2(self.act(self.fc1(x)))


class Block(nn.Module):
    """A pre-norm transformer block on tokens [N, T, E]: x + attn(norm1(x)), then x + mlp(norm2(x))."""

    def __init__(self, dim: int, num_heads: int, mlp_ratio: float):
        super().__init__()
        self.norm1 = nn.LayerNorm(dim, eps=LAYER_NORM_EPS)
        self.attn = Attention(dim, num_heads)
        self.norm2 = nn.LayerNorm(dim, eps=LAYER_NORM_EPS)
        self.mlp = Mlp(dim, int(dim * mlp_ratio))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = x + self.attn(self.norm1(x))
        return x + self.mlp(self.norm2(x))

    def forward_class_token(self, x: torch.Tensor) -> torch.Tensor:
        """Tokens [N, T, E] → forward(x)[:, :1]: the class token's output [N, 1, E], the rest not computed."""
        x = x[:, :1] + self.attn.forward_class_token(self.norm1(x))
        return x + self.mlp(self.norm2(x))

    def forward_with_attention(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Tokens [N, T, E] → ([N, T, E], the block's attention [N, heads, T, T])."""
        out, attn = self.attn.forward_with_attention(self.norm1(x))
        x = x + out
        return x + self.mlp(self.norm2(x)), attn


class VisionTransformer(nn.Module):
    """Images [N, in_chans, img_size, img_size] float → logits [N, num_classes].

    The images are cut into grid × grid patches of patch_size² pixels (grid = img_size // patch_size; 12 × 12 =
    144 for 50 and 4), each embedded to embed_dim; a learned class token goes first, a learned position
    embedding [1, 1 + n_patches, E] is added, `depth` pre-norm blocks of `num_heads`-head attention and an MLP
    of mlp_ratio·E hidden units follow, then a LayerNorm, and the class token's vector goes through the Linear
    head. The keys of `state_dict()` are timm's: cls_token, pos_embed, patch_embed.proj.*, blocks.{i}.norm1.*,
    blocks.{i}.attn.qkv.*, blocks.{i}.attn.proj.*, blocks.{i}.norm2.*, blocks.{i}.mlp.fc1.*, blocks.{i}.mlp.fc2.*,
    norm.*, head.* (each .weight and .bias)."""

    def __init__(
        self,
        img_size: int = 50,
        patch_size: int = 4,
        in_chans: int = 3,
        num_classes: int = 185,
        embed_dim: int = 42,
        depth: int = 6,
        num_heads: int = 6,
        mlp_ratio: float = 4.0,
    ):
        super().__init__()
        # The construction order is timm's, so that the default initialisations of the layers draw from the
        # random generator in the same order, and `_init_weights` below then draws as timm's does.
        self.patch_embed = PatchEmbed(img_size, patch_size, in_chans, embed_dim)
        self.image_size: int = img_size
        self.grid: int = self.patch_embed.grid
        self.n_patches: int = self.patch_embed.n_patches
        self.embed_dim, self.depth, self.num_heads = embed_dim, depth, num_heads
        self.out_features: int = num_classes
        self.cls_token = nn.Parameter(torch.empty(1, 1, embed_dim))
        self.pos_embed = nn.Parameter(torch.empty(1, 1 + self.n_patches, embed_dim))
        self.blocks = nn.Sequential(*(Block(embed_dim, num_heads, mlp_ratio) for _ in range(depth)))
        self.norm = nn.LayerNorm(embed_dim, eps=LAYER_NORM_EPS)
        self.head = nn.Linear(embed_dim, num_classes)
        self._init_weights()

    def _init_weights(self) -> None:
        """timm's default ('') scheme: pos_embed ~ truncated N(0, 0.02²), cls_token ~ N(0, 1e-6²), every Linear
        weight ~ truncated N(0, 0.02²) with a zero bias (in module order); the patch convolution keeps PyTorch's
        default initialisation and the LayerNorms ones and zeros."""
        trunc_normal_(self.pos_embed, std=0.02)
        nn.init.normal_(self.cls_token, std=1e-6)
        for module in self.modules():
            if isinstance(module, nn.Linear):
                trunc_normal_(module.weight, std=0.02)
                nn.init.zeros_(module.bias)

    def _tokens(self, x: torch.Tensor) -> torch.Tensor:
        """Images [N, C, S, S] → tokens [N, 1 + n_patches, E]: the class token, then the patches, plus pos_embed."""
        patches = self.patch_embed(x)
        cls = self.cls_token.expand(patches.shape[0], -1, -1)
        return torch.cat([cls, patches], dim=1) + self.pos_embed

    def _block_list(self) -> list[Block]:
        return [cast(Block, block) for block in self.blocks]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Images [N, in_chans, img_size, img_size] float → logits [N, num_classes]."""
        blocks = self._block_list()
        tokens = self._tokens(x)
        for block in blocks[:-1]:
            tokens = block(tokens)
        # only the class token leaves the last block: its query alone (the same function, ~1/6 less work)
        tokens = blocks[-1].forward_class_token(tokens) if blocks else tokens
        return self.head(self.norm(tokens)[:, 0])

    def forward_with_attention(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Images [N, in_chans, img_size, img_size] → (logits [N, num_classes], attention [N, depth, heads, n_patches]).

        The logits are forward's (computed with explicit attention instead of the fused kernel, equal to
        float rounding). The attention is, for every block and head, the class token's row of the softmax
        attention (softmax(q kᵀ · head_dim^-0.5) of the class-token query over all 1 + n_patches keys), with
        the class → class entry dropped and NOT renormalised: each row is in [0, 1] and sums to 1 minus the
        attention the class token pays to itself. Patch p is at grid row p // grid, column p % grid."""
        tokens = self._tokens(x)
        maps = []
        for block in self._block_list():
            tokens, attn = block.forward_with_attention(tokens)
            maps.append(attn[:, :, 0, 1:])  # [N, heads, n_patches]
        logits = self.head(self.norm(tokens)[:, 0])
        return logits, torch.stack(maps, dim=1)
