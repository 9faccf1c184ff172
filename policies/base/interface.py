"""The narrow interface between a flow-matching base VLA and the ActMem plug-in.

The plug-in (policies/plugin/) depends only on what is here. Another base (openpi's or LeRobot's pi0.5) is
adapted by wrapping it to this shape: encode the prefix once per query into per-layer K/V, expose its
action-expert pieces (action embedding, time conditioning, blocks, output head) with the block calling
convention below, and evaluate its velocity field optionally with one extra K/V group per layer.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import torch
from torch import nn


@dataclass(frozen=True)
class KV:
    """One attention source: keys and values (B, kv_heads, T, head_dim) and which of the T tokens are valid (B, T)."""

    k: torch.Tensor
    v: torch.Tensor
    mask: torch.Tensor


@dataclass(frozen=True)
class PrefixKV:
    """The prefix K/V of every VLM layer, computed once per query (the prefix never attends to the suffix)."""

    layers: tuple[KV, ...]


@dataclass(frozen=True)
class ObsBatch:
    """A batch of model-ready observations (already normalised and tokenised by policies/transforms.py).

    images: (B, cameras, 3, S, S) in [-1, 1] or None (low-dim mode); text: (B, T) word tokens, text_mask (B, T);
    state: (B, 7) normalised; objects: (B, k) normalised or None.
    """

    images: torch.Tensor | None
    text: torch.Tensor
    text_mask: torch.Tensor
    state: torch.Tensor
    objects: torch.Tensor | None

    @property
    def batch_size(self) -> int:
        return self.state.shape[0]


class ExpertBlock(Protocol):
    """One action-expert block: action tokens h (B, H, W) and flow-time condition cond (B, C) -> new h.

    It attends jointly to `prefix` (its VLM layer's K/V) and to its own action tokens (bidirectional); `extra`,
    when given, is a further K/V group attended with its own softmax and ADDED to the attention output, so a
    zero value projection leaves the block exactly as it was (how history K/V enter without changing the base).
    """

    def __call__(self, h: torch.Tensor, cond: torch.Tensor, prefix: KV, extra: KV | None) -> torch.Tensor: ...


class ExpertParts(NamedTuple):
    """The action expert in pieces the PAE copies: embed (x -> h), time (tau -> cond), blocks, head ((h, cond) -> v)."""

    embed: nn.Module
    time: nn.Module
    blocks: Sequence[nn.Module]
    head: nn.Module


class FlowBase(Protocol):
    """A memoryless flow-matching VLA: tau = 0 noise -> 1 actions, v = dA/dtau, n Euler steps."""

    horizon: int
    action_dim: int
    num_steps: int
    depth: int
    kv_heads: int
    head_dim: int

    def encode_prefix(self, batch: ObsBatch) -> PrefixKV: ...

    def velocity(
        self, x: torch.Tensor, tau: torch.Tensor, prefix: PrefixKV, extra: Sequence[KV | None] | None = None
    ) -> torch.Tensor: ...

    def expert_parts(self) -> ExpertParts: ...


def run_expert(
    parts: ExpertParts,
    layer_ids: Sequence[int],
    x: torch.Tensor,
    tau: torch.Tensor,
    prefix: PrefixKV,
    extra: Sequence[KV | None] | None = None,
) -> torch.Tensor:
    """The expert's velocity: block j reads the prefix K/V of VLM layer layer_ids[j] (and extra[j] if given).

    Shared by the base (layer_ids = 0..L-1) and the PAE (the AE layers it was copied from), so a copied block
    keeps reading its own layer's prefix K/V.
    """
    h = parts.embed(x)
    cond = parts.time(tau)
    for j, (block, layer) in enumerate(zip(parts.blocks, layer_ids, strict=True)):
        h = block(h, cond, prefix.layers[layer], None if extra is None else extra[j])
    return parts.head(h, cond)
