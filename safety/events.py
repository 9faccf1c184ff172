"""The supervisor's states and the events it keeps: small frozen records a recorder can log as they are."""

from __future__ import annotations

import enum
from dataclasses import dataclass


class SafetyState(enum.Enum):
    NORMAL = "normal"
    REDUCED_SPEED = "reduced_speed"  # near the cell's boundary, or asked for: the speed limit is scaled down
    PROTECTIVE_STOP = "protective_stop"  # a controlled stop, then holding; needs an acknowledged reset
    ESTOP = "estop"  # the controller halted (driver.estop(), or its own e-stop/collision/error); needs a reset

    @property
    def moving_allowed(self) -> bool:
        return self in (SafetyState.NORMAL, SafetyState.REDUCED_SPEED)


@dataclass(frozen=True)
class SafetyEvent:
    """One transition or intervention. `stamp_ns` is the robot time of the last state the supervisor saw."""

    stamp_ns: int
    tick: int
    kind: str  # protective_stop, estop, reset, reduced_speed, normal_speed, clamped, policy_stale, policy_fresh
    reason: str
    from_state: str
    to_state: str

    def describe(self) -> str:
        change = f"{self.from_state} -> {self.to_state}" if self.from_state != self.to_state else self.to_state
        return f"tick {self.tick}: {self.kind} ({change}): {self.reason}"
