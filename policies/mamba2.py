"""Mamba-2 in pure PyTorch: the chunked SSD form for training, the recurrent step for inference.

Both carry the same state, (conv, ssm), across calls, so a long history is processed block by block at a fixed
cost per block. Padded steps (mask False) do not exist for the layer: they change neither state (the chunked form
compacts valid steps to the front, and dt = 0 on the tail) and output zeros. Equations: Dao & Gu 2024 (SSD),
as summarised in ../shared/reference/actmem-method.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn


@dataclass(frozen=True)
class Mamba2State:
    """conv: the last `d_conv` pre-conv inputs (B, conv_dim, d_conv); ssm: h (B, heads, headdim, d_state)."""

    conv: torch.Tensor
    ssm: torch.Tensor


def segsum(x: torch.Tensor) -> torch.Tensor:
    """(..., T) -> (..., T, T) with [i, j] = x[j+1] + ... + x[i] for i >= j and -inf above the diagonal."""
    t = x.shape[-1]
    x = x[..., None].expand(*x.shape, t)
    below = torch.tril(torch.ones(t, t, dtype=torch.bool, device=x.device), diagonal=-1)
    sums = torch.cumsum(x.masked_fill(~below, 0.0), dim=-2)
    keep = torch.tril(torch.ones(t, t, dtype=torch.bool, device=x.device), diagonal=0)
    return sums.masked_fill(~keep, float("-inf"))


def ssd_chunked(
    x: torch.Tensor, a: torch.Tensor, b: torch.Tensor, c: torch.Tensor, chunk: int, initial: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """The SSD scan h_t = exp(a_t) h_{t-1} + x_t b_t^T, y_t = h_t c_t, in chunks of length `chunk`.

    x: (B, T, H, P) (already multiplied by dt), a: (B, T, H) (dt * A), b, c: (B, T, H, N), initial: (B, H, P, N).
    Returns y (B, T, H, P) and the final state (B, H, P, N). T is padded with no-op steps to a chunk multiple.
    """
    batch, length = x.shape[:2]
    chunk = min(chunk, length)  # a short block is one chunk (any chunk length gives the same result)
    pad = (-length) % chunk
    if pad:
        x, b, c = (F.pad(t, (0, 0, 0, 0, 0, pad)) for t in (x, b, c))
        a = F.pad(a, (0, 0, 0, pad))
    n_chunks = (length + pad) // chunk
    x, a, b, c = (t.reshape(batch, n_chunks, chunk, *t.shape[2:]) for t in (x, a, b, c))
    a = a.permute(0, 3, 1, 2)  # (B, H, chunks, chunk)
    a_cum = torch.cumsum(a, dim=-1)
    # 1. within each chunk (the quadratic, attention-like form)
    decay = torch.exp(segsum(a))
    y_diag = torch.einsum("bclhn,bcshn,bhcls,bcshp->bclhp", c, b, decay, x)
    # 2. the state each chunk leaves, from its own inputs
    to_end = torch.exp(a_cum[..., -1:] - a_cum)
    states = torch.einsum("bclhn,bhcl,bclhp->bchpn", b, to_end, x)
    # 3. pass states between chunks, starting from the carried state
    states = torch.cat([initial[:, None], states], dim=1)
    chunk_decay = torch.exp(segsum(F.pad(a_cum[..., -1], (1, 0))))
    states = torch.einsum("bhzc,bchpn->bzhpn", chunk_decay, states)
    states, final = states[:, :-1], states[:, -1]
    # 4. each chunk's incoming state, read out inside the chunk
    y_off = torch.einsum("bclhn,bchpn,bhcl->bclhp", c, states, torch.exp(a_cum))
    y = (y_diag + y_off).reshape(batch, n_chunks * chunk, *x.shape[3:])
    return y[:, :length], final


class Mamba2(nn.Module):
    """One Mamba-2 mixer (one B/C group): in_proj -> causal conv -> SSD -> gated RMSNorm -> out_proj."""

    def __init__(
        self, d_model: int, d_state: int, headdim: int, expand: int = 2, d_conv: int = 4, chunk: int = 32,
        dt_min: float = 1e-3, dt_max: float = 0.1, dt_floor: float = 1e-4,
    ) -> None:
        super().__init__()
        self.d_inner = expand * d_model
        if self.d_inner % headdim:
            raise ValueError(f"Mamba2 headdim ({headdim}) must divide expand * d_model ({self.d_inner})")
        self.d_state, self.headdim, self.d_conv, self.chunk = d_state, headdim, d_conv, chunk
        self.heads = self.d_inner // headdim
        self.conv_dim = self.d_inner + 2 * d_state
        self.in_proj = nn.Linear(d_model, self.d_inner + self.conv_dim + self.heads, bias=False)
        conv = nn.Conv1d(self.conv_dim, self.conv_dim, d_conv, groups=self.conv_dim, bias=True)
        self.conv_weight = nn.Parameter(conv.weight.detach().squeeze(1).clone())  # (conv_dim, d_conv)
        self.conv_bias = nn.Parameter(conv.bias.detach().clone())
        dt = torch.exp(torch.rand(self.heads) * (math.log(dt_max) - math.log(dt_min)) + math.log(dt_min))
        dt = dt.clamp_min(dt_floor)
        self.dt_bias = nn.Parameter(dt + torch.log(-torch.expm1(-dt)))  # softplus(dt_bias) = dt
        self.A_log = nn.Parameter(torch.log(torch.empty(self.heads).uniform_(1.0, 16.0)))
        self.D = nn.Parameter(torch.ones(self.heads))
        self.norm_weight = nn.Parameter(torch.ones(self.d_inner))
        self.out_proj = nn.Linear(self.d_inner, d_model, bias=False)

    def init_state(self, batch: int, dtype: torch.dtype, device: torch.device) -> Mamba2State:
        return Mamba2State(
            conv=torch.zeros(batch, self.conv_dim, self.d_conv, dtype=dtype, device=device),
            ssm=torch.zeros(batch, self.heads, self.headdim, self.d_state, dtype=dtype, device=device),
        )

    def _split(self, zxbcdt: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        return torch.split(zxbcdt, [self.d_inner, self.conv_dim, self.heads], dim=-1)

    def _output(self, y: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """Gated RMSNorm (normalise y * silu(z)), then out_proj."""
        g = y * F.silu(z)
        g = g * torch.rsqrt(g.pow(2).mean(-1, keepdim=True) + 1e-6) * self.norm_weight
        return self.out_proj(g)

    def forward(
        self, u: torch.Tensor, state: Mamba2State, mask: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, Mamba2State]:
        """Chunked form over u (B, T, d_model) continuing `state`; mask (B, T) marks the real steps."""
        batch, length, _ = u.shape
        if length == 0:
            return self.out_proj.weight.new_zeros(batch, 0, u.shape[2]), state
        if mask is None:
            lengths = torch.full((batch,), length, dtype=torch.long, device=u.device)
        else:
            order = torch.argsort((~mask).to(torch.int8), dim=1, stable=True)  # real steps first, in order
            u = torch.gather(u, 1, order[..., None].expand_as(u))
            lengths = mask.sum(dim=1)
        valid = torch.arange(length, device=u.device)[None, :] < lengths[:, None]
        u = torch.where(valid[..., None], u, 0.0)  # padded content (even NaN) must not reach the state
        z, xbc, dt = self._split(self.in_proj(u))
        xbc = xbc.transpose(1, 2)  # (B, conv_dim, T)
        window = torch.cat([state.conv[..., 1:], xbc], dim=-1)
        conv = F.conv1d(window, self.conv_weight[:, None, :], self.conv_bias, groups=self.conv_dim)
        history = torch.cat([state.conv, xbc], dim=-1)
        index = lengths[:, None, None] + torch.arange(self.d_conv, device=u.device)
        new_conv = torch.gather(history, 2, index.expand(batch, self.conv_dim, self.d_conv))
        x, b, c = torch.split(F.silu(conv).transpose(1, 2), [self.d_inner, self.d_state, self.d_state], dim=-1)
        dt = F.softplus(dt + self.dt_bias) * valid[..., None]
        a = -torch.exp(self.A_log)
        x = x.reshape(batch, length, self.heads, self.headdim)
        bh = b[:, :, None, :].expand(batch, length, self.heads, self.d_state)
        ch = c[:, :, None, :].expand(batch, length, self.heads, self.d_state)
        y, ssm = ssd_chunked(x * dt[..., None], dt * a, bh, ch, self.chunk, state.ssm)
        y = (y + self.D[:, None] * x).reshape(batch, length, self.d_inner)
        out = torch.where(valid[..., None], self._output(y, z), 0.0)
        if mask is not None:
            out = torch.zeros_like(out).scatter(1, order[..., None].expand_as(out), out)
        return out, Mamba2State(new_conv, ssm)

    def step(
        self, u: torch.Tensor, state: Mamba2State, mask: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, Mamba2State]:
        """Recurrent form for one step u (B, d_model); where mask (B,) is False the state is kept, output 0."""
        if mask is not None:
            u = torch.where(mask[:, None], u, 0.0)
        z, xbc, dt = self._split(self.in_proj(u))
        conv_state = torch.cat([state.conv[..., 1:], xbc[..., None]], dim=-1)
        xbc = F.silu((conv_state * self.conv_weight).sum(-1) + self.conv_bias)
        x, b, c = torch.split(xbc, [self.d_inner, self.d_state, self.d_state], dim=-1)
        dt = F.softplus(dt + self.dt_bias)  # (B, H)
        x = x.reshape(-1, self.heads, self.headdim)
        decay = torch.exp(dt * -torch.exp(self.A_log))
        ssm = state.ssm * decay[..., None, None] + (dt[..., None] * x)[..., None] * b[:, None, None, :]
        y = (ssm * c[:, None, None, :]).sum(-1) + self.D[:, None] * x
        out = self._output(y.reshape(-1, self.d_inner), z)
        if mask is None:
            return out, Mamba2State(conv_state, ssm)
        keep = mask[:, None]
        new = Mamba2State(
            torch.where(keep[..., None], conv_state, state.conv), torch.where(keep[..., None, None], ssm, state.ssm)
        )
        return torch.where(keep, out, 0.0), new
