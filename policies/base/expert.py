"""The action expert (pi0.5 style): action tokens, adaRMS flow-time conditioning, blocks reading prefix K/V.

Each block's modulation (scale, shift, gate) comes from the flow-time condition through a zero-initialised
linear map, so a fresh block is the identity (adaLN-Zero) and the network starts simple.
"""

from __future__ import annotations

import torch
from torch import nn

from policies.base.interface import KV
from policies.base.layers import QKV, GatedMLP, attention, merge_heads, rms, sincos_embedding


def _zero_linear(fan_in: int, fan_out: int) -> nn.Linear:
    layer = nn.Linear(fan_in, fan_out)
    nn.init.zeros_(layer.weight)
    nn.init.zeros_(layer.bias)
    return layer


class ActionEmbed(nn.Module):
    """Noisy actions (B, H, 7) -> tokens (B, H, width), with a learned position per chunk step."""

    def __init__(self, action_dim: int, horizon: int, width: int) -> None:
        super().__init__()
        self.proj = nn.Linear(action_dim, width)
        self.position = nn.Parameter(torch.randn(horizon, width) * 0.02)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.proj(x) + self.position


class TimeEmbed(nn.Module):
    """Flow time tau (B,) -> condition (B, width): sin-cos embedding, then an MLP (pi0.5's time_mlp)."""

    def __init__(self, width: int) -> None:
        super().__init__()
        self.width = width
        self.mlp = nn.Sequential(nn.Linear(width, width), nn.SiLU(), nn.Linear(width, width), nn.SiLU())

    def forward(self, tau: torch.Tensor) -> torch.Tensor:
        return self.mlp(sincos_embedding(tau, self.width))


class ExpertBlock(nn.Module):
    """Attention over [prefix K/V of its VLM layer, its own action tokens] (+ an extra group), then an MLP."""

    def __init__(self, width: int, mlp: int, heads: int, kv_heads: int, head_dim: int) -> None:
        super().__init__()
        self.attn_mod = _zero_linear(width, 3 * width)
        self.qkv = QKV(width, heads, kv_heads, head_dim)
        self.out = nn.Linear(heads * head_dim, width, bias=False)
        self.mlp_mod = _zero_linear(width, 3 * width)
        self.mlp = GatedMLP(width, mlp)

    def forward(self, h: torch.Tensor, cond: torch.Tensor, prefix: KV, extra: KV | None) -> torch.Tensor:
        scale, shift, gate = self.attn_mod(cond)[:, None].chunk(3, dim=-1)
        q, k, v = self.qkv(rms(h) * (1 + scale) + shift)
        own = torch.ones(k.shape[0], k.shape[2], dtype=torch.bool, device=k.device)
        keys = torch.cat([prefix.k, k], dim=2)
        values = torch.cat([prefix.v, v], dim=2)
        att = attention(q, keys, values, torch.cat([prefix.mask, own], dim=1))
        if extra is not None:
            att = att + attention(q, extra.k, extra.v, extra.mask)
        h = h + gate * self.out(merge_heads(att))
        scale, shift, gate = self.mlp_mod(cond)[:, None].chunk(3, dim=-1)
        return h + gate * self.mlp(rms(h) * (1 + scale) + shift)


class ActionHead(nn.Module):
    """Final adaRMS norm and projection to the velocity (B, H, 7)."""

    def __init__(self, width: int, action_dim: int) -> None:
        super().__init__()
        self.mod = _zero_linear(width, 2 * width)
        self.proj = nn.Linear(width, action_dim)

    def forward(self, h: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        scale, shift = self.mod(cond)[:, None].chunk(2, dim=-1)
        return self.proj(rms(h) * (1 + scale) + shift)
