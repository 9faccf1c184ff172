"""The one Driver protocol every arm implementation follows, and the state it reports.

A driver is hardware I/O only: it never decides whether a motion is safe. It accepts only targets sealed by the
safety supervisor (`safety.approval.ApprovedTarget`), so nothing can stream to an arm around the supervisor.
Lifecycle (like ros2_control's): DISCONNECTED -connect-> CONNECTED (read only) -enable-> ENABLED (streams) and back
through disable/close; an e-stop or fault puts it in FAULT until `clear_fault`.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from safety.approval import ApprovedTarget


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

    @property
    def is_fault(self) -> bool:
        return self.mode in (RobotMode.ERROR, RobotMode.ESTOP, RobotMode.COLLISION)


@runtime_checkable
class Driver(Protocol):
    """Connect, enable, read, stream, stop, disable, close. Every method returns quickly (no blocking motion)."""

    arm_name: str

    def connect(self) -> None: ...

    def enable(self) -> None: ...

    def read_state(self) -> RobotState: ...

    def send(self, target: ApprovedTarget) -> None:
        """Stream one servo-rate joint target (rad) and gripper opening; only supervisor-approved targets."""

    def stop(self) -> None:
        """Controlled stop: decelerate and hold position, stay enabled."""

    def estop(self) -> None:
        """Emergency stop: halt now and refuse motion until `clear_fault`."""

    def clear_fault(self) -> None: ...

    def disable(self) -> None: ...

    def close(self) -> None: ...

    def __enter__(self) -> "Driver": ...

    def __exit__(self, *exc) -> None: ...
