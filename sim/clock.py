"""Clocks that pace the control loop: the twin's simulated time, or the wall clock on hardware."""

from __future__ import annotations

from sim.twin import Twin


class TwinClock:
    """Simulated time: sleeping until t advances the physics to t. The loop runs as fast as the CPU allows."""

    simulated = True

    def __init__(self, twin: Twin):
        self.twin = twin
        self._t0_ns = round(twin.time * 1e9)

    def now_ns(self) -> int:
        return round(self.twin.time * 1e9) - self._t0_ns

    def sleep_until(self, t_ns: int) -> None:
        self.twin.step_to((t_ns + self._t0_ns) / 1e9)
