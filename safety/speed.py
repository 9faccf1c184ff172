"""The supervisor's speed scale: reduced speed (near the cell boundary, or asked for) and the ramp-in after a start.

The supervisor owns the states and their events; this keeps the counters that decide when reduced speed ends on its
own and how far the ramp-in has come, so the scale applied to the velocity limit each tick is one call.
"""

from __future__ import annotations

import math

from safety.events import SafetyState

RECOVER_S = 0.25  # clear of the boundary this long before reduced speed ends on its own
PROBE_S = 0.04  # and the first this-long at full speed, simulated, must keep every stopping path clear


class SpeedGovernor:
    def __init__(self, servo_period: float, reduced_scale: float, ramp_in_s: float):
        self.reduced_scale = reduced_scale
        self.requested: str | None = None  # why reduced speed was asked for; None when it was not
        self._clear_ticks = 0
        self._recover_ticks = math.ceil(RECOVER_S / servo_period)
        self._ramp_ticks = round(ramp_in_s / servo_period)
        self._ramp_start = 0

    def restart(self, tick: int) -> None:
        """Ramp in from zero speed, starting at `tick`."""
        self._ramp_start = tick

    def scale(self, tick: int, state: SafetyState) -> float:
        """The fraction of the velocity limit allowed at `tick` in `state`."""
        scale = self.reduced_scale if state is SafetyState.REDUCED_SPEED else 1.0
        if self._ramp_ticks:
            scale *= min(1.0, (tick - self._ramp_start + 1) / self._ramp_ticks)
        return scale

    def not_clear(self) -> None:
        """Count this tick as near the boundary: reduced speed does not end before another RECOVER_S."""
        self._clear_ticks = 0

    def recovered(self, near: bool) -> bool:
        """One approved tick: True once clear of the boundary long enough, and nobody asks for reduced speed."""
        self._clear_ticks = 0 if near else self._clear_ticks + 1
        return self._clear_ticks >= self._recover_ticks and not self.requested
