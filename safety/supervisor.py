"""The safety supervisor: every target passes here on its way to a driver, at every servo tick.

Per tick, before the driver: the measured state must be believable and follow the last command (safety.measured);
the proposal must be 7 finite numbers; the joint target is shaped to the position, velocity and acceleration limits
(safety.limits); the pose it asks for, its stopping path (safety.stopping) and a subsample of the source's lookahead
(safety.ahead) must clear the workspace, the table and self-collision (safety.envelope). Every approved target has
a checked controlled stop, so when anything fails the supervisor stops along a checked path, never by a jump.

States: normal -> reduced speed (safety.speed: near the boundary, asked for, or when full speed's stopping path would
leave the envelope and the reduced one does not) -> protective stop (controlled stop, hold) -> e-stop (the controller
halts). Leaving a stop takes `reset(tick, acknowledged_by)`, refused while the cause persists (safety.resume), and
ramps back in from the measured pose. Every transition is a SafetyEvent with its reason.
"""
from __future__ import annotations

import math

import numpy as np

from stack.core.state import RobotState
from safety.approval import ApprovedTarget, CommandedArm, _mint_approved
from safety.config import SafetyConfig
from safety.ahead import MotionAhead
from safety.envelope import Envelope
from safety.events import SafetyEvent, SafetyState
from safety.limits import BRAKING, GRIPPER, MotionLimiter, describe_flags
from safety.measured import MeasuredMonitor
from safety.proposals import malformed
from safety.resume import check_acknowledged, check_reset, check_start
from safety.speed import PROBE_S, SpeedGovernor
from safety.stopping import StopPlan
from safety.watchdog import FeedbackWatchdog, PolicyWatchdog
from stack.description import ArmSpec
from stack.core.errors import EStopEngaged, SafetyStop, StackError
from stack.core.proposal import Proposal

__all__ = ["SafetyConfig", "SafetyEvent", "SafetyState", "SafetySupervisor"]

_LIMIT_TOLERANCE = 1e-6  # rad: stopping-path extrema may touch the margin, not cross it


class SafetySupervisor:
    """Owns the command path to one driver. Call `start` once the driver is enabled, then `command` every tick."""

    def __init__(self, arm: ArmSpec, driver: CommandedArm, servo_period: float, config: SafetyConfig = SafetyConfig()):
        self.arm, self.driver, self.servo_period = arm, driver, servo_period
        self.config = config = config.for_arm(arm.name)
        dt = servo_period
        self.q_low = arm.q_min + config.joints.position_margin
        self.q_high = arm.q_max - config.joints.position_margin
        self._low_tol, self._high_tol = self.q_low - _LIMIT_TOLERANCE, self.q_high + _LIMIT_TOLERANCE
        self.v_max = arm.v_max * config.speed_scale  # the hard velocity cap; reduced speed and ramps scale it
        self.a_max = arm.a_max * config.joints.acceleration_scale
        stop_a, stop_j = arm.a_max * config.stop.deceleration_scale, arm.j_max * config.stop.deceleration_scale
        self.limiter = MotionLimiter(self.q_low, self.q_high, self.v_max, self.a_max, stop_a, stop_j, dt)
        self.envelope = Envelope(arm, config)
        self.ahead = MotionAhead(self.envelope, self.q_low, self.q_high, config.collision, servo_period)
        self._probe = StopPlan(arm.dof, self.v_max, stop_a, stop_j)  # the stop from each candidate, for checking
        self._stop = StopPlan(arm.dof, self.v_max, stop_a, stop_j)  # the stop being executed
        self.feedback = FeedbackWatchdog(math.ceil(config.watchdog.feedback_timeout_s / dt))
        self.policy = PolicyWatchdog(math.ceil(config.watchdog.policy_timeout_s / dt))
        self.measured = MeasuredMonitor(arm.q_min, arm.q_max, arm.v_max, dt, config.measured)
        self.speed = SpeedGovernor(dt, config.reduced_speed_scale, config.stop.ramp_in_s)
        self._probe_ticks = max(1, round(PROBE_S / dt))  # ticks at full speed looked ahead before leaving reduced
        self._probe_every = math.ceil(self._probe_ticks / 5)
        self.state = SafetyState.NORMAL
        self.events: list[SafetyEvent] = []
        self.last_approved: ApprovedTarget | None = None
        n = arm.dof
        self._q, self._v, self._a = np.zeros(n), np.zeros(n), np.zeros(n)  # the commanded motion
        self._cand, self._cand_v, self._cand_a = np.zeros(n), np.zeros(n), np.zeros(n)
        self._step = np.zeros(n)  # the proposal's last per-tick motion
        self._x = np.zeros(n)  # the last proposed joint target
        self._stopping = False  # streaming self._stop: a protective stop, or a soft one (stale policy, joint limit)
        self._policy_stale = False
        self._stop_t = 0.0
        self._driver_lost = False
        self._clamps = 0  # the kinds of limiting seen in the current run of limited ticks
        self._last_state: RobotState | None = None

    # --- the per-tick path -------------------------------------------------------------------------------------
    def start(self, state: RobotState, tick: int = 0) -> None:
        """Begin from where the arm really is, so the first target is a hold, never a jump."""
        self._last_state = state
        check_start(state, self.envelope, self.measured)
        self._restart_from(state, tick)

    def command(self, proposal: Proposal, state: RobotState, tick: int) -> ApprovedTarget:
        """Check `proposal` (6 joints rad + gripper, optional lookahead), send what is safe, return what was sent."""
        if self.last_approved is None:
            raise SafetyStop("SafetySupervisor.command() before start(); call start(state) once the driver is enabled")
        if self._observe(state, tick):
            return self.last_approved  # e-stopped: nothing is sent
        if not self.state.moving_allowed:
            return self._stop_step(tick, state)
        problem = malformed(proposal, self.arm.dof)
        if problem:
            return self._stop_now(tick, state, problem)
        if not self.policy.feed(proposal.stale):
            return self._stop_now(tick, state, f"policy stale for {self.policy.stale_ticks * self.servo_period:.3f} s "
                                               "(no new chunk); holding")
        if proposal.stale:
            self._x[:] = np.asarray(proposal.target, dtype=float)[: self.arm.dof]
            if not self._policy_stale:
                self._policy_stale = True
                if not self._stopping:
                    self._begin_stop()
                self._event(tick, "policy_stale", "the source has no fresh plan; decelerating to a hold")
            return self._stop_step(tick, state)
        if self._policy_stale:
            self._policy_stale = False
            self._event(tick, "policy_fresh", "fresh plan again; moving on from the commanded state")
        return self._approve(proposal, tick, state)

    def continue_stop(self, state: RobotState, tick: int) -> ApprovedTarget:
        """One tick of a stop without a source (the loop winding down after a fault): stream the stop, then hold."""
        if self.last_approved is None:
            raise SafetyStop("SafetySupervisor.continue_stop() before start()")
        if self._observe(state, tick):
            return self.last_approved
        if self.state.moving_allowed:
            self.protective_stop(tick, "no target source; stopping")
        return self._stop_step(tick, state)

    @property
    def at_rest(self) -> bool:
        """The commanded motion has stopped (or the controller halted): nothing more to stream for a stop."""
        return self.state is SafetyState.ESTOP or self._driver_lost or (not self._stopping and not np.any(self._v))

    # --- stops, e-stops, speed, reset --------------------------------------------------------------------------
    def protective_stop(self, tick: int, reason: str) -> None:
        """Controlled stop along the current motion, then hold; streamed by the following ticks."""
        if not self.state.moving_allowed:
            return
        if not self._stopping:
            self._begin_stop()
        self._to(SafetyState.PROTECTIVE_STOP, tick, "protective_stop", reason)

    def estop(self, tick: int, reason: str) -> None:
        """Halt now: driver.estop(); the controller refuses motion until its fault is cleared and we are reset."""
        if self.state is SafetyState.ESTOP:
            return
        self._stopping = False
        self._to(SafetyState.ESTOP, tick, "estop", reason)
        try:
            self.driver.estop()
        except StackError as err:
            self._event(tick, "estop", f"driver.estop() failed ({type(err).__name__}: {err}); the controller must "
                                       "halt on its own (stream timeout)")

    def driver_failed(self, tick: int, error: BaseException) -> None:
        """A driver call raised: nothing can be streamed any more, so ask the controller itself to stop."""
        self._driver_lost = True
        self._stopping = False
        if self.state is SafetyState.ESTOP:
            return
        if isinstance(error, EStopEngaged):  # the hardware has halted the arm; nothing to ask of the controller
            self._to(SafetyState.ESTOP, tick, "estop", f"the arm's own e-stop is engaged ({error})")
            return
        reason = f"driver failed: {type(error).__name__}: {error}"
        try:
            self.driver.stop()
        except StackError as err:
            self.estop(tick, f"{reason}; driver.stop() failed too ({type(err).__name__}: {err})")
            return
        self._to(SafetyState.PROTECTIVE_STOP, tick, "protective_stop", f"{reason}; the controller was told to stop")

    def reduce_speed(self, tick: int, reason: str) -> None:
        """Scale the speed limit down until `restore_speed` (an operator's or an entry point's request)."""
        self.speed.requested = reason
        if self.state is SafetyState.NORMAL:
            self._to(SafetyState.REDUCED_SPEED, tick, "reduced_speed", f"requested: {reason}")

    def restore_speed(self, tick: int, reason: str = "request withdrawn") -> None:
        self.speed.requested = None
        if self.state is SafetyState.REDUCED_SPEED and not self.ahead.near:
            self._to(SafetyState.NORMAL, tick, "normal_speed", reason)

    def reset(self, tick: int, acknowledged_by: str) -> None:
        """Leave a stop on an explicit, named acknowledgement; refused while its cause persists."""
        if check_acknowledged(acknowledged_by, self.state.moving_allowed, self._stopping):
            return
        state = self.driver.read_state()
        check_reset(state, self.feedback, self.envelope, self.measured)
        self._last_state = state
        self._restart_from(state, tick)
        target = SafetyState.REDUCED_SPEED if self.speed.requested else SafetyState.NORMAL
        self._to(target, tick, "reset", f"acknowledged by {acknowledged_by}; ramping in from the measured pose")

    # --- internals ---------------------------------------------------------------------------------------------
    def _restart_from(self, state: RobotState, tick: int) -> None:
        self._q[:] = self._x[:] = state.q
        self._v[:] = self._a[:] = 0.0
        self._stopping = self._driver_lost = self._policy_stale = False
        self._clamps = 0
        self.speed.restart(tick)
        self.policy.restart()
        self.feedback.restart(state.seq)
        self.measured.restart(state)
        self.last_approved = _mint_approved(self._q, state.gripper, self.servo_period, tick, state.stamp_ns)

    def _observe(self, state: RobotState, tick: int) -> bool:
        """Take in one robot state (faults, feedback freshness); True when e-stopped and nothing may be sent."""
        self._last_state = state
        fresh = self.feedback.feed(state.seq)
        if state.is_fault and self.state is not SafetyState.ESTOP:
            self._stopping = False  # the controller halted on its own
            self._to(SafetyState.ESTOP, tick, "estop",
                     f"driver reports {state.mode.value}: {state.message or 'no message'}")
        if self.state is SafetyState.ESTOP:
            return True
        problem = self.measured.check(state, None if self._driver_lost else self._q)
        if problem and not self.state.moving_allowed:  # not even following its stop: the controller must halt
            self.estop(tick, problem)
            return True
        if problem:  # the arm is not where it was told to be, or its feedback cannot be believed
            self.protective_stop(tick, problem)
        if not fresh and self.state.moving_allowed:
            self.protective_stop(tick, f"no fresh robot state for {self.feedback.stale_ticks} ticks "
                                       f"({self.feedback.stale_ticks * self.servo_period:.3f} s, seq stuck at "
                                       f"{state.seq})")
        return False

    def _approve(self, proposal: Proposal, tick: int, state: RobotState) -> ApprovedTarget:
        dof = self.arm.dof
        target = np.asarray(proposal.target, dtype=float)
        gripper = min(max(float(target[dof]), 0.0), 1.0)
        flags, crossing = self._shape(target[:dof], self.speed.scale(tick, self.state))
        breach = "" if crossing else self.ahead.check(self._probe, gripper, proposal.lookahead, tick)
        slowed = ""
        if breach and self.state is SafetyState.NORMAL:
            # Full speed's stopping path reaches the boundary; reduced speed's is shorter and may not. Slow down
            # rather than stop: the target sent still has a checked stop, so the invariant holds either way.
            slow_flags, slow_crossing = self._shape(target[:dof], self.speed.scale(tick, SafetyState.REDUCED_SPEED))
            if not slow_crossing and not self.ahead.check(self._probe, gripper, proposal.lookahead, tick):
                flags, slowed, breach = slow_flags, breach, ""
        np.subtract(target[:dof], self._x, out=self._step)
        self._x[:] = target[:dof]
        flags |= (GRIPPER if gripper != target[dof] else 0) | (BRAKING if crossing else 0)
        new = flags & ~self._clamps
        if new:  # one event per kind of limiting in a run of limited ticks, not one per tick
            self._event(tick, "clamped", describe_flags(new, target, self.q_low, self.q_high, crossing))
        self._clamps = self._clamps | flags if flags else 0
        if crossing:
            # Brake along the stop already checked from the last target; shaping resumes once a target fits again.
            if not self._stopping:
                self._begin_stop()
            return self._stop_step(tick, state)
        if breach:
            return self._stop_now(tick, state, breach)
        self._stopping = False  # a soft stop (joint limit) ends when a target fits again
        self._update_speed_state(tick, target[:dof], gripper, slowed)
        return self._send(self._cand, self._cand_v, self._cand_a, gripper, tick, state)

    def _shape(self, target: np.ndarray, scale: float) -> tuple[int, str]:
        """Shape `target` at `scale` into the candidate and plan its stop: the limiter's bits, any limit crossed."""
        flags = self.limiter.shape(target, self._q, self._v, self._x, scale, self._cand)
        self._differences()
        self._probe.plan(self._cand, self._cand_v, self._cand_a)
        return flags, self._probe.crossing(self._low_tol, self._high_tol)

    def _differences(self) -> None:
        """The candidate's velocity and acceleration as the per-tick differences the arm sees (not Ruckig's
        continuous ones, for a stop), so that shaping or another stop can take over without a step in acceleration."""
        np.subtract(self._cand, self._q, out=self._cand_v)
        self._cand_v /= self.servo_period
        np.subtract(self._cand_v, self._v, out=self._cand_a)
        self._cand_a /= self.servo_period

    def _update_speed_state(self, tick: int, target: np.ndarray, gripper: float, slowed: str) -> None:
        """`slowed`: why full speed was refused this tick ('' when it was not)."""
        if slowed:
            self.speed.not_clear()
            self._to(SafetyState.REDUCED_SPEED, tick, "reduced_speed", f"slowing down: at full speed the {slowed}")
            return
        recovered = self.speed.recovered(self.ahead.near)
        if self.state is SafetyState.NORMAL and self.ahead.near:
            self._to(SafetyState.REDUCED_SPEED, tick, "reduced_speed",
                     f"near the cell boundary: {self.ahead.nearest_words()}")
        elif self.state is SafetyState.REDUCED_SPEED and recovered and self._clear_at_full_speed(tick, target,
                                                                                                   gripper):
            self._to(SafetyState.NORMAL, tick, "normal_speed", "clear of the cell boundary again")

    def _clear_at_full_speed(self, tick: int, target: np.ndarray, gripper: float) -> bool:
        """Whether the first PROBE_S at full speed, simulated with the proposal moving on as it did, keep every
        stopping path clear of the boundary and of its reduced-speed band.

        The slowed arm lags its plan, and its short stopping path can be clear where full speed, closing that lag,
        soon is not: without this look, reduced speed would end and a few ticks later slow down again, or stop.
        Not clear: stay slow, and look again once the arm has been clear for another while.
        """
        dt, q, v = self.servo_period, self._cand.copy(), self._cand_v.copy()
        shaped = np.empty_like(q)  # (a rare look, so plain arrays: at most once per RECOVER_S)
        for k in range(1, self._probe_ticks + 1):
            proposal = target + k * self._step
            self.limiter.shape(proposal, q, v, proposal - self._step, self.speed.scale(tick + k, SafetyState.NORMAL),
                               shaped)
            v_next = (shaped - q) / dt
            a = (v_next - v) / dt
            q, v = shaped.copy(), v_next
            if k > 1 and k % self._probe_every:
                continue  # (above 125 Hz, about 5 stops checked: the first, the longest while the arm accelerates)
            self._probe.plan(q, v, a)
            if self._probe.crossing(self._low_tol, self._high_tol) or self.ahead.check(self._probe, gripper, None,
                                                                                        tick) or self.ahead.near:
                self.speed.not_clear()
                return False
        return True

    def _begin_stop(self) -> None:
        self._stop.plan(self._q, self._v, self._a)
        self._stop_t = 0.0
        self._stopping = self._stop.duration > 0

    def _stop_now(self, tick: int, state: RobotState, reason: str) -> ApprovedTarget:
        self.protective_stop(tick, reason)
        return self._stop_step(tick, state)

    def _stop_step(self, tick: int, state: RobotState) -> ApprovedTarget:
        """Stream the next sample of the controlled stop (checked when it was planned), or hold once at rest."""
        if self._driver_lost:
            return self.last_approved
        gripper = self.last_approved.gripper
        if self._stopping:
            self._stop_t += self.servo_period
            self._stop.position(self._stop_t, self._cand)
            self._differences()
            self._stopping = self._stop_t < self._stop.duration
            return self._send(self._cand, self._cand_v, self._cand_a, gripper, tick, state)
        self._cand_v[:] = 0.0
        return self._send(self._q, self._cand_v, self._cand_v, gripper, tick, state)

    def _send(self, q: np.ndarray, v: np.ndarray, a: np.ndarray, gripper: float, tick: int,
              state: RobotState) -> ApprovedTarget:
        target = _mint_approved(q, gripper, self.servo_period, tick, state.stamp_ns)
        self.driver.send(target)
        self._q[:] = q
        self._v[:] = v
        self._a[:] = a
        self.last_approved = target
        return target

    def _to(self, new: SafetyState, tick: int, kind: str, reason: str) -> None:
        stamp = self._last_state.stamp_ns if self._last_state is not None else 0
        self.events.append(SafetyEvent(stamp, tick, kind, reason, self.state.value, new.value))
        self.state = new

    def _event(self, tick: int, kind: str, reason: str) -> None:
        self._to(self.state, tick, kind, reason)
