"""Transformer building blocks shared by the VLM and the action expert (Gemma-like, no framework magic)."""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

EPS = 1e-6


def rms(x: torch.Tensor) -> torch.Tensor:
    """RMS normalisation over the last axis, without a learned scale (adaRMS supplies its own)."""
    return x * torch.rsqrt(x.pow(2).mean(-1, keepdim=True) + EPS)


class RMSNorm(nn.Module):
    def __init__(self, width: int) -> None:
        super().__init__()
        self.weight = nn.Parameter(torch.ones(width))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return rms(x) * self.weight


class GatedMLP(nn.Module):
    """Gemma's feed-forward: down(gelu(gate(x)) * up(x))."""

    def __init__(self, width: int, hidden: int) -> None:
        super().__init__()
        self.gate = nn.Linear(width, hidden, bias=False)
        self.up = nn.Linear(width, hidden, bias=False)
        self.down = nn.Linear(hidden, width, bias=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.down(F.gelu(self.gate(x), approximate="tanh") * self.up(x))


class QKV(nn.Module):
    """Query/key/value projections with grouped K/V heads (pi0: 8 query heads, 1 K/V head)."""

    def __init__(self, width: int, heads: int, kv_heads: int, head_dim: int) -> None:
        super().__init__()
        self.heads, self.kv_heads, self.head_dim = heads, kv_heads, head_dim
        self.q = nn.Linear(width, heads * head_dim, bias=False)
        self.k = nn.Linear(width, kv_heads * head_dim, bias=False)
        self.v = nn.Linear(width, kv_heads * head_dim, bias=False)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        b, t, _ = x.shape
        q = self.q(x).view(b, t, self.heads, self.head_dim).transpose(1, 2)
        k = self.k(x).view(b, t, self.kv_heads, self.head_dim).transpose(1, 2)
        v = self.v(x).view(b, t, self.kv_heads, self.head_dim).transpose(1, 2)
        return q, k, v


def attention(q: torch.Tensor, k: torch.Tensor, v: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Softmax attention of q (B, Hq, Tq, D) over k, v (B, Hkv, Tk, D) where mask (B, Tk) is True.

    Query heads are grouped onto K/V heads (GQA) without copying K/V. Returns (B, Hq, Tq, D).
    """
    grouped = k.shape[1] != q.shape[1]
    return F.scaled_dot_product_attention(q, k, v, attn_mask=mask[:, None, None, :], enable_gqa=grouped)


def merge_heads(x: torch.Tensor) -> torch.Tensor:
    """(B, H, T, D) -> (B, T, H*D)."""
    b, h, t, d = x.shape
    return x.transpose(1, 2).reshape(b, t, h * d)


def sincos_embedding(tau: torch.Tensor, width: int, min_period: float = 4e-3, max_period: float = 4.0) -> torch.Tensor:
    """openpi's sine-cosine embedding of the flow time, (B,) -> (B, width)."""
    if width % 2:
        raise ValueError(f"sincos_embedding width must be even, got {width}")
    fraction = torch.linspace(0.0, 1.0, width // 2, dtype=tau.dtype, device=tau.device)
    period = min_period * (max_period / min_period) ** fraction
    angle = tau[:, None] * (2 * math.pi / period)[None, :]
    return torch.cat([torch.sin(angle), torch.cos(angle)], dim=-1)
