"""The measured arm, as every layer sees it: one feedback sample and the stack's words for the arm's mode.

Drivers produce these, the supervisor and the loop read them, logs record them; none of those needs the others to
know what a RobotState is, so it lives in the ground package.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np


class RobotMode(enum.Enum):
    """What the arm is doing, in the stack's words (each driver maps its controller's codes onto these)."""

    DISCONNECTED = "disconnected"
    DISABLED = "disabled"  # powered, brakes on or servo off: readable, not commandable
    ENABLED = "enabled"  # servo on, accepts streamed targets
    ERROR = "error"  # controller fault: needs clear_fault
    ESTOP = "estop"  # emergency stop pressed (hardware or software)
    COLLISION = "collision"  # controller detected a collision and stopped


@dataclass(frozen=True)
class RobotState:
    """One feedback sample. `seq` increases with every fresh sample, so a watchdog can tell stale from new."""

    stamp_ns: int  # monotonic ns (simulated ns on the twin) when measured
    seq: int
    q: np.ndarray  # (6,) rad
    dq: np.ndarray  # (6,) rad/s
    gripper: float  # opening in [0, 1]
    mode: RobotMode
    collision: bool = False
    message: str = ""  # the controller's own words for an error, if any
    extra: dict = field(default_factory=dict)  # driver-specific readings (currents, temperatures, raw mode codes)
    # The arm's own clock when it measured (ns; None where the device has none and stamp_ns is all there is). A
    # stamp taken on arrival bunches when a late host drains a backlog; checks of motion over time use this one.
    device_ns: int | None = None

    @property
    def is_fault(self) -> bool:
        return self.mode in (RobotMode.ERROR, RobotMode.ESTOP, RobotMode.COLLISION)
