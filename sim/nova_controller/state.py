"""The emulated controller's own state - power, enable, e-stops, errors, collision, pause, queue ids - and the
RobotMode and SafetyState it reports. Plain data and rules, no sockets or threads, so it is easy to test and read.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from drivers.dobot.modes import NovaMode, SafetyBit, safety_state


@dataclass
class ControllerState:
    powered: bool = True
    powering_until: float | None = None  # PowerOn in progress (mode INIT) until this time (time.monotonic() s)
    enabled: bool = False
    enabling_until: float | None = None  # EnableRobot in progress (mode BRAKE_OPEN)
    estop_button: bool = False  # the physical button (test hook); only releasing it clears it
    estop_command: bool = False  # EmergencyStop(1); EmergencyStop(0) releases it
    estop_since: float | None = None  # time.monotonic() s of the press (the 500 ms power-off rule)
    error: str = ""  # a latched alarm ("emergency stop", ...) until ClearError
    collision: bool = False
    paused: bool = False
    tcp_mode: bool = True  # False: every command is answered "Control Mode Is Not Tcp"
    speed_factor: int = 100
    load_kg: float = 0.0
    center_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    last_command_id: int = 0  # the id given to the newest queue command
    current_command_id: int = 0  # the queue command executing (or last executed)
    running: bool = False  # a queue motion (MovJ) is executing
    moving: bool = False  # joints are moving (SafetyState bit 4)
    tool_do: list[int] = field(default_factory=lambda: [0, 0])

    @property
    def estopped(self) -> bool:
        return self.estop_button or self.estop_command

    @property
    def in_error(self) -> bool:
        return self.estopped or bool(self.error) or self.collision

    def mode(self) -> NovaMode:
        if self.estopped or self.error:
            return NovaMode.ERROR  # error has priority over every other mode
        if self.collision:
            return NovaMode.COLLISION
        if not self.powered:
            return NovaMode.INIT if self.powering_until is not None else NovaMode.POWEROFF
        if self.enabling_until is not None:
            return NovaMode.BRAKE_OPEN
        if not self.enabled:
            return NovaMode.DISABLED
        if self.paused:
            return NovaMode.PAUSE
        return NovaMode.RUNNING if self.running else NovaMode.ENABLE

    def safety_byte(self) -> int:
        present = []
        if self.estopped:
            present.append(SafetyBit.ESTOP)
        if self.estop_button:
            present.append(SafetyBit.SYSTEM_ESTOP)
        if self.estop_command:
            present.append(SafetyBit.USER_ESTOP)
        if self.collision:
            present.append(SafetyBit.PROTECTIVE_STOP)
        if self.moving:
            present.append(SafetyBit.MOVING)
        return safety_state(*present)

    def next_command_id(self) -> int:
        self.last_command_id += 1
        return self.last_command_id

    def clear_error(self) -> None:
        """ClearError: drops the collision and any latched alarm, unless an e-stop is still pressed."""
        self.collision = False
        if not self.estopped:
            self.error = ""
            self.estop_since = None
