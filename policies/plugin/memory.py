"""Execution memory: an N-layer Mamba-2 over executed-action blocks, (m_t, S_t) = Mamba2(A_exec_{t-s}, S_{t-s}).

Actions (normalised, 7-dim) are projected to d_m; pre-norm residual Mamba-2 layers; a final RMSNorm. m_t is the
output at the last VALID action fed so far (the recurrent state already summarises everything before it, so the
freshest read-out is used rather than a pooled one); before any action m_t = 0. Training runs the chunked form
over whole episodes; at inference each executed block continues the carried state, either through the chunked
form (one call per block: what the runner does, ~2x faster on CPU for s = 10) or action by action through `step`;
all three give the same m_t and S_t, at a cost per block independent of how long the episode has run.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from policies.config import ACTION_DIM, PluginConfig
from policies.mamba2 import Mamba2, Mamba2State


@dataclass(frozen=True)
class MemoryState:
    """S_t (one Mamba-2 state per layer) and m_t (B, d_m)."""

    layers: tuple[Mamba2State, ...]
    m: torch.Tensor


class ExecutionMemory(nn.Module):
    def __init__(self, cfg: PluginConfig) -> None:
        super().__init__()
        d = cfg.mamba_width
        self.width = d
        self.in_proj = nn.Linear(ACTION_DIM, d)
        self.norms = nn.ModuleList(nn.RMSNorm(d, eps=1e-6) for _ in range(cfg.mamba_layers))
        self.mixers = nn.ModuleList(
            Mamba2(d, cfg.mamba_state, cfg.mamba_headdim, cfg.mamba_expand, cfg.mamba_conv, cfg.mamba_chunk)
            for _ in range(cfg.mamba_layers)
        )
        self.out_norm = nn.RMSNorm(d, eps=1e-6)

    def init_state(self, batch: int, dtype: torch.dtype, device: torch.device) -> MemoryState:
        """The empty history at episode start."""
        layers = tuple(mixer.init_state(batch, dtype, device) for mixer in self.mixers)
        return MemoryState(layers, torch.zeros(batch, self.width, dtype=dtype, device=device))

    def forward(
        self, actions: torch.Tensor, state: MemoryState, mask: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, MemoryState]:
        """Chunked form: actions (B, T, 7) after `state` -> per-step outputs (B, T, d_m) (0 where masked), new state."""
        h = self.in_proj(actions)
        new_layers = []
        for norm, mixer, layer_state in zip(self.norms, self.mixers, state.layers, strict=True):
            y, layer_state = mixer(norm(h), layer_state, mask)
            h = h + y
            new_layers.append(layer_state)
        out = self.out_norm(h)
        if mask is not None:
            out = torch.where(mask[..., None], out, 0.0)
        return out, MemoryState(tuple(new_layers), self._last_valid(out, mask, state.m))

    def step(self, state: MemoryState, action: torch.Tensor, valid: torch.Tensor) -> MemoryState:
        """Recurrent form: one executed action (B, 7); where valid (B,) is False nothing changes."""
        layers, h = [], self.in_proj(action)
        for norm, mixer, layer_state in zip(self.norms, self.mixers, state.layers, strict=True):
            y, layer_state = mixer.step(norm(h), layer_state, valid)
            h = h + y
            layers.append(layer_state)
        return MemoryState(tuple(layers), torch.where(valid[:, None], self.out_norm(h), state.m))

    @staticmethod
    def _last_valid(out: torch.Tensor, mask: torch.Tensor | None, previous: torch.Tensor) -> torch.Tensor:
        if mask is None:
            return out[:, -1]
        steps = torch.arange(out.shape[1], device=out.device)
        last = torch.where(mask, steps, -1).max(dim=1).values  # (B,), -1 where nothing was valid
        picked = out[torch.arange(out.shape[0], device=out.device), last.clamp_min(0)]
        return torch.where((last >= 0)[:, None], picked, previous)
