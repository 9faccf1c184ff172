"""Flow-matching arithmetic shared by the base and the plug-in (the paper's convention).

tau = 0 is Gaussian noise, tau = 1 the action chunk: A^tau = (1 - tau) eps + tau A, velocity target A - eps,
and n Euler steps A^{tau + 1/n} = A^tau + v / n at tau = 0, 1/n, ..., (n-1)/n. (openpi runs time the other way,
t = 1 - tau; an adapter for an openpi model converts.)
"""

from __future__ import annotations

from collections.abc import Callable

import torch

Velocity = Callable[[torch.Tensor, torch.Tensor, int], torch.Tensor]


def euler(x: torch.Tensor, num_steps: int, velocity: Velocity) -> torch.Tensor:
    """Integrate from tau = 0 to 1; `velocity(x, tau, step)` may switch experts by the step index."""
    for step in range(num_steps):
        tau = torch.full((x.shape[0],), step / num_steps, dtype=x.dtype, device=x.device)
        x = x + velocity(x, tau, step) / num_steps
    return x


def interpolate(noise: torch.Tensor, actions: torch.Tensor, tau: torch.Tensor) -> torch.Tensor:
    t = tau.view(-1, *([1] * (actions.dim() - 1)))
    return (1 - t) * noise + t * actions


def masked_flow_loss(
    velocity: torch.Tensor, noise: torch.Tensor, actions: torch.Tensor, mask: torch.Tensor
) -> torch.Tensor:
    """Mean squared velocity error || v - (A - eps) ||^2 over the valid chunk positions mask (B, H)."""
    err = (velocity - (actions - noise)).pow(2).mean(dim=-1)
    weight = mask.to(err.dtype)
    return (err * weight).sum() / weight.sum().clamp_min(1.0)


def sample_tau_beta(batch: int, generator: torch.Generator, dtype: torch.dtype, device: torch.device) -> torch.Tensor:
    """pi0's training times: openpi's t ~ Beta(1.5, 1) * 0.999 + 0.001, here tau = 1 - t (more weight near noise)."""
    u = torch.rand(batch, generator=generator, dtype=dtype, device=device)
    return 1.0 - (u.pow(1.0 / 1.5) * 0.999 + 0.001)


def sample_tau_uniform(
    batch: int, high: float, generator: torch.Generator, dtype: torch.dtype, device: torch.device
) -> torch.Tensor:
    """tau ~ U[0, high]: the plug-in's training times (high = r, the handover point)."""
    return torch.rand(batch, generator=generator, dtype=dtype, device=device) * high
