"""The safety supervisor: every target passes here on its way to a driver, at every servo tick.

It checks the proposal (finite numbers, joint limits with a margin, per-tick step within the velocity limit),
seals what it approves (`safety.approval`) and sends it. A proposal that cannot be made safe by clamping leads to a
protective stop: the arm holds the last approved target. Every intervention is kept as an event with its reason.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from drivers.base import Driver, RobotState
from safety.approval import ApprovedTarget, seal_target
from stack.description import ArmSpec
from stack.errors import SafetyStop
from stack.proposal import Proposal
from stack.settings import require


class SafetyState(enum.Enum):
    NORMAL = "normal"
    PROTECTIVE_STOP = "protective_stop"  # holding; needs an acknowledged reset
    ESTOP = "estop"


@dataclass(frozen=True)
class SafetyConfig:
    position_margin: float = 0.05  # rad kept clear of every joint limit
    speed_scale: float = 1.0  # fraction of the arm's velocity limit a target may ask for

    def __post_init__(self):
        require(0 <= self.position_margin < 0.5, "safety.position_margin",
                f"must be in [0, 0.5) rad, got {self.position_margin}", "use 0.05")
        require(0 < self.speed_scale <= 1, "safety.speed_scale", f"must be in (0, 1], got {self.speed_scale}",
                "use 1.0 for full speed, less to slow the arm")


@dataclass(frozen=True)
class SafetyEvent:
    tick: int
    kind: str  # "clamped", "protective_stop", "estop", "reset"
    reason: str


class SafetySupervisor:
    """Owns the command path to one driver. Call `start` once the driver is enabled, then `command` every tick."""

    def __init__(self, arm: ArmSpec, driver: Driver, servo_period: float, config: SafetyConfig = SafetyConfig()):
        self.arm, self.driver, self.servo_period, self.config = arm, driver, servo_period, config
        self.q_low = arm.q_min + config.position_margin
        self.q_high = arm.q_max - config.position_margin
        self.max_step = arm.v_max * config.speed_scale * servo_period
        self.state = SafetyState.NORMAL
        self.events: list[SafetyEvent] = []
        self.last_approved: ApprovedTarget | None = None
        self._q = np.zeros(arm.dof)

    def start(self, state: RobotState, tick: int = 0) -> None:
        """Begin from where the arm really is, so the first target is a hold, never a jump."""
        self.last_approved = seal_target(state.q, state.gripper, self.servo_period, tick, state.stamp_ns)

    def command(self, proposal: Proposal, state: RobotState, tick: int) -> ApprovedTarget:
        """Check `proposal.target` (6 joints rad + gripper), send what is safe, return what was sent."""
        if self.last_approved is None:
            raise SafetyStop("SafetySupervisor.command() before start(); call start(state) once the driver is enabled")
        if state.is_fault and self.state is SafetyState.NORMAL:
            self.protective_stop(tick, f"driver reports {state.mode.value}: {state.message or 'no message'}")
        if self.state is not SafetyState.NORMAL:
            return self._send_hold(tick, state)
        proposal = np.asarray(proposal.target, dtype=float)
        if proposal.shape != (self.arm.dof + 1,) or not np.all(np.isfinite(proposal)):
            self.protective_stop(tick, f"proposal not 7 finite numbers: {np.array2string(proposal, precision=3)}")
            return self._send_hold(tick, state)
        np.clip(proposal[: self.arm.dof], self.q_low, self.q_high, out=self._q)
        if not np.array_equal(self._q, proposal[: self.arm.dof]):
            self._event(tick, "clamped", "target outside joint limits (with margin); clamped")
        step = self._q - self.last_approved.q
        if np.any(np.abs(step) > self.max_step):
            np.clip(step, -self.max_step, self.max_step, out=step)
            self._q[:] = self.last_approved.q + step
            self._event(tick, "clamped", "step beyond the velocity limit; clamped")
        gripper = float(np.clip(proposal[self.arm.dof], 0.0, 1.0))
        target = seal_target(self._q, gripper, self.servo_period, tick, state.stamp_ns)
        self.driver.send(target)
        self.last_approved = target
        return target

    def protective_stop(self, tick: int, reason: str) -> None:
        if self.state is SafetyState.NORMAL:
            self.state = SafetyState.PROTECTIVE_STOP
            self._event(tick, "protective_stop", reason)
            self.driver.stop()

    def estop(self, tick: int, reason: str) -> None:
        if self.state is not SafetyState.ESTOP:
            self.state = SafetyState.ESTOP
            self._event(tick, "estop", reason)
            self.driver.estop()

    def reset(self, tick: int, acknowledged_by: str) -> None:
        """Leave a stop only on an explicit, named acknowledgement."""
        if not acknowledged_by:
            raise SafetyStop("reset needs an acknowledgement naming who reset it")
        self._event(tick, "reset", f"acknowledged by {acknowledged_by}")
        self.state = SafetyState.NORMAL

    def _send_hold(self, tick: int, state: RobotState) -> ApprovedTarget:
        held = self.last_approved
        if not state.is_fault:
            held = seal_target(held.q, held.gripper, self.servo_period, tick, state.stamp_ns)
            self.driver.send(held)
            self.last_approved = held
        return held

    def _event(self, tick: int, kind: str, reason: str) -> None:
        if self.events and self.events[-1].kind == kind == "clamped" and self.events[-1].reason == reason:
            return  # one event per episode of clamping, not one per tick
        self.events.append(SafetyEvent(tick, kind, reason))
