"""The PreAction Expert and the history K/V it reads.

The PAE is P action-expert blocks COPIED from selected layers of the fine-tuned AE (with copies of the AE's action
embedding, time MLP and output head, so it can adapt end to end while the AE stays frozen). Copied block j keeps
reading the prefix K/V of the VLM layer its source AE layer read. With P < L the PAE is a shallower network
(Shallow-pi style); with every layer copied and the history's value projection at zero it IS the AE.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence

import torch
from torch import nn

from policies.base.interface import KV, ExpertParts, FlowBase, PrefixKV, run_expert


class HistoryKV(nn.Module):
    """m_t (B, d_m) -> `tokens` history keys/values for each of `layers` expert blocks.

    The value projection starts at zero: the block adds the history attention (its own softmax) to its output, so
    a fresh plug-in leaves the expert exactly as it was and learning starts from the base's behaviour.
    """

    def __init__(self, width: int, layers: int, tokens: int, kv_heads: int, head_dim: int) -> None:
        super().__init__()
        self.tokens, self.kv_heads, self.head_dim = tokens, kv_heads, head_dim
        size = tokens * kv_heads * head_dim
        self.keys = nn.ModuleList(nn.Linear(width, size) for _ in range(layers))
        self.values = nn.ModuleList(nn.Linear(width, size) for _ in range(layers))
        for v in self.values:
            nn.init.zeros_(v.weight)
            nn.init.zeros_(v.bias)

    def forward(self, m: torch.Tensor) -> tuple[KV, ...]:
        b = m.shape[0]
        mask = torch.ones(b, self.tokens, dtype=torch.bool, device=m.device)
        shape = (b, self.tokens, self.kv_heads, self.head_dim)
        return tuple(
            KV(k(m).view(shape).transpose(1, 2), v(m).view(shape).transpose(1, 2), mask)
            for k, v in zip(self.keys, self.values, strict=True)
        )


class PreActionExpert(nn.Module):
    """Trainable copies of the AE's layers `source_layers` (and of its embedding, time MLP and head)."""

    def __init__(self, base: FlowBase, source_layers: Sequence[int]) -> None:
        super().__init__()
        parts = base.expert_parts()
        self.source_layers = tuple(source_layers)
        self.embed = copy.deepcopy(parts.embed)
        self.time = copy.deepcopy(parts.time)
        self.blocks = nn.ModuleList(copy.deepcopy(parts.blocks[i]) for i in self.source_layers)
        self.head = copy.deepcopy(parts.head)
        self.requires_grad_(True)

    def velocity(
        self, x: torch.Tensor, tau: torch.Tensor, prefix: PrefixKV, history: Sequence[KV] | None
    ) -> torch.Tensor:
        parts = ExpertParts(self.embed, self.time, self.blocks, self.head)
        return run_expert(parts, self.source_layers, x, tau, prefix, history)
