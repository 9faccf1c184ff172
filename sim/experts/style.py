"""Human-like variation for the scripted experts: how fast, how high, how long they pause, how they approach.

A teleoperator is not a robot: no two demonstrations have the same speed, pauses or approach. `Style.sample` draws
one operator's habits per episode (from the episode's seed, so reruns are identical); `pause()` and `stretch()`
draw the per-occurrence variation. Within an episode the poses an expert returns to (a hover above the button)
stay fixed, so repeated stages look the same: that is the aliasing the memory must resolve.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class StyleRanges:
    """Where each habit is drawn from (uniform). Durations are divided by `speed`."""

    speed: tuple[float, float] = (0.95, 1.2)
    hover: tuple[float, float] = (0.055, 0.075)  # m above the grasp for approaches
    lift: tuple[float, float] = (0.045, 0.065)  # m a bowl is lifted in a cycle (3 cm counts as a lift)
    carry: tuple[float, float] = (0.13, 0.17)  # m TCP height for carrying across the table
    approach: tuple[float, float] = (-0.012, 0.012)  # m hover offset along the fingers' width (a slanted descent)
    yaw: tuple[float, float] = (-0.05, 0.05)  # rad added to grasp yaws
    grasp: tuple[float, float] = (-0.003, 0.003)  # m grasp / place offsets (x, y)
    pause: tuple[float, float] = (0.05, 0.25)  # s, each pause
    jitter: float = 0.08  # +- fraction of each move's duration


@dataclass(frozen=True)
class Style:
    speed: float
    hover: float
    lift: float
    carry: float
    approach: float
    yaw: float
    grasp: tuple[float, float]
    ranges: StyleRanges
    rng: np.random.Generator = field(repr=False, compare=False)

    @staticmethod
    def sample(rng: np.random.Generator, ranges: StyleRanges = StyleRanges()) -> "Style":
        return Style(
            speed=float(rng.uniform(*ranges.speed)),
            hover=float(rng.uniform(*ranges.hover)),
            lift=float(rng.uniform(*ranges.lift)),
            carry=float(rng.uniform(*ranges.carry)),
            approach=float(rng.uniform(*ranges.approach)),
            yaw=float(rng.uniform(*ranges.yaw)),
            grasp=(float(rng.uniform(*ranges.grasp)), float(rng.uniform(*ranges.grasp))),
            ranges=ranges,
            rng=rng,
        )

    def stretch(self, seconds: float) -> float:
        """A move's duration for this operator, this time."""
        j = self.ranges.jitter
        return seconds / self.speed * float(self.rng.uniform(1 - j, 1 + j))

    def pause(self, extra: float = 0.0) -> float:
        return extra + float(self.rng.uniform(*self.ranges.pause))

    def offset(self) -> np.ndarray:
        """A fresh small place offset (x, y) for putting something down."""
        return self.rng.uniform(*self.ranges.grasp, size=2)
