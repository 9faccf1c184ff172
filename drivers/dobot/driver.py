"""NovaDriver: a DOBOT Nova (or anything speaking its V4 TCP protocol) behind the Driver protocol.

Two connections: the dashboard (29999) for commands, ServoJ streaming included, and the 8 ms feedback stream
(30004) read on its own thread. The driver reports only what fresh feedback says: `seq` grows with each new packet,
and `read_state` raises DriverFault once no packet has arrived within `feedback_timeout_s` - stale state is never
handed out as fresh. Radians go in and out; degrees exist only in the codec.

The servo thread never waits on the controller: `send` writes ServoJ and returns; the dashboard's reader matches
the replies, and a refusal (ProtocolError, e.g. -3 once the e-stop is pressed) or a silent controller (DriverFault)
is raised by the next tick's `read_state` or `send`. Targets are checked here too (finite, inside the joint limits),
sealed or not. The raw dashboard can move the arm around the supervisor, so it is reachable only through
`unsafe_dashboard(reason)`, which the tests use and the stack never does.
"""

from __future__ import annotations

import time


from stack.core.state import RobotMode, RobotState
from drivers.dobot import feedback
from drivers.dobot.commands import joints_from_deg, joints_to_deg
from drivers.dobot.config import NovaConfig
from drivers.dobot.dashboard import DashboardClient
from drivers.dobot.feedback_reader import FeedbackReader
from drivers.dobot.modes import NovaMode, describe, to_robot_mode
from drivers.guard import check_target
from drivers.lifecycle import Lifecycle, Stage
from safety.approval import ApprovedTarget
from stack.description import ArmSpec
from stack.core.errors import ConfigError, DriverFault, ProtocolError

_FAULT_MODES = (RobotMode.ERROR, RobotMode.ESTOP, RobotMode.COLLISION)
_REFUSALS_THAT_MEAN_FAULT = (-2, -3, -4)  # in error state, e-stop pressed, powered off


class NovaDriver:
    def __init__(self, arm: ArmSpec, config: NovaConfig = NovaConfig()):
        if config.load_kg is not None and config.load_kg > arm.payload_kg:
            raise ConfigError("nova.load_kg", f"{config.load_kg} kg exceeds the {arm.name} payload range "
                              f"[0, {arm.payload_kg}] kg", f"give a load in [0, {arm.payload_kg}]")
        self.arm, self.config, self.arm_name = arm, config, arm.name
        self.lifecycle = Lifecycle(f"NovaDriver({config.host}:{config.dashboard_port})")
        self._dashboard = DashboardClient(config.host, config.dashboard_port, config.connect_timeout_s,
                                          config.reply_timeout_s, config.max_outstanding_replies)
        self.feedback = FeedbackReader(config.host, config.feedback_port, config.connect_timeout_s)
        self._raw = bytearray(feedback.PACKET_SIZE)
        self._packet = feedback.view(self._raw)
        self._gripper = 1.0  # last commanded opening: the packet carries no gripper reading
        self._gripper_closed: bool | None = None
        self._software_estop = False
        self.close_problem = ""

    @property
    def last_command_id(self) -> int:
        """The queue command id the controller gave the last ServoJ it answered."""
        return self._dashboard.last_servo_id

    @property
    def outstanding_replies(self) -> int:
        """Streamed commands written and not yet answered (bounded by nova.max_outstanding_replies)."""
        return self._dashboard.outstanding

    def unsafe_dashboard(self, reason: str) -> DashboardClient:
        """The raw dashboard client: it can move the arm with no supervisor in the way (MovJ, ServoJ). For tests
        and bench set-up only, with the reason in words; nothing in the stack calls this."""
        if not reason or not reason.strip():
            raise ConfigError("unsafe_dashboard(reason)", "needs a reason in words",
                              "say why the supervisor is bypassed, e.g. 'test: a queue motion runs'")
        return self._dashboard

    # --- lifecycle -----------------------------------------------------------------------------------------------
    def connect(self) -> None:
        self.lifecycle.require("connect", Stage.DISCONNECTED)
        try:
            self.feedback.start()
            self._dashboard.connect()
            self._wait_for(lambda p: True, self.config.connect_timeout_s, "a first feedback packet")
            code = int(self._packet["cr_robot_type"])
            if code not in (0, self.arm.robot_type_code):
                raise ConfigError("arm", f"the controller reports CRRobotType {code}, not {self.arm.name} "
                                  f"({self.arm.robot_type_code})", "pass the --arm that is really connected")
        except BaseException:
            self._close_sockets()
            self.lifecycle.to(Stage.CLOSED)
            raise
        self.lifecycle.to(Stage.CONNECTED)

    def enable(self) -> None:
        """Power on if needed, EnableRobot, and return once feedback shows ENABLE (streaming before that fails)."""
        self.lifecycle.require("enable", Stage.CONNECTED)
        self._latest_packet()
        mode = self._mode_code()
        if to_robot_mode(mode, int(self._packet["safety_state"]), int(self._packet["collision_state"])) in _FAULT_MODES:
            raise DriverFault(f"cannot enable: the controller is faulted ({self._describe()}); call clear_fault()")
        if mode == NovaMode.POWEROFF:
            self._dashboard.power_on(self.config.power_on_timeout_s)
            self._wait_for(lambda p: int(p["robot_mode"]) in (NovaMode.DISABLED, NovaMode.ENABLE),
                           self.config.power_on_timeout_s, "power-on (RobotMode 4 DISABLED)")
        self._dashboard.enable_robot(self.config.load_kg, self.config.enable_timeout_s)
        self._wait_for(lambda p: int(p["robot_mode"]) == NovaMode.ENABLE, self.config.enable_timeout_s,
                       "RobotMode 5 ENABLE")
        self._dashboard.speed_factor(self.config.speed_factor)
        self.lifecycle.to(Stage.ENABLED)

    def disable(self) -> None:
        self.lifecycle.require("disable", Stage.ENABLED, Stage.CONNECTED)
        self._dashboard.disable_robot()
        self.lifecycle.to(Stage.CONNECTED)

    def close(self) -> None:
        """Stop the arm if it was streaming, then close both sockets (the controller takes one dashboard client)."""
        if self.lifecycle.stage is Stage.ENABLED:
            try:
                self._dashboard.stop()
            except DriverFault as err:  # the link is already gone; the controller holds on its own
                self.close_problem = str(err)
        self._close_sockets()
        self.lifecycle.to(Stage.CLOSED)

    def __enter__(self) -> "NovaDriver":
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- I/O -----------------------------------------------------------------------------------------------------
    def read_state(self) -> RobotState:
        self.lifecycle.require("read_state", Stage.CONNECTED, Stage.ENABLED, Stage.FAULT)
        self._replies()
        seq, stamp = self._latest_packet()
        age_s = (time.monotonic_ns() - stamp) / 1e9
        if age_s > self.config.feedback_timeout_s:
            if self.lifecycle.stage is Stage.ENABLED:
                self.lifecycle.to(Stage.FAULT)
            stats = self.feedback.stats()
            raise DriverFault(f"feedback stalled: no fresh packet from {self.config.host}:{self.config.feedback_port} "
                              f"for {age_s * 1e3:.0f} ms (nova.feedback_timeout_s = {self.config.feedback_timeout_s}); "
                              f"last problem: {stats.last_problem or 'none'}; check the link, then clear_fault()")
        p = self._packet
        mode_code, safety, collision = self._mode_code(), int(p["safety_state"]), int(p["collision_state"])
        mode = to_robot_mode(mode_code, safety, collision)
        message = ""
        if mode in _FAULT_MODES:
            message = describe(mode_code, safety, collision)
            if self.lifecycle.stage is Stage.ENABLED:
                self.lifecycle.to(Stage.FAULT)
        return RobotState(
            stamp_ns=stamp,
            seq=seq,
            q=joints_from_deg(p["q_actual"]),
            dq=joints_from_deg(p["qd_actual"]),
            gripper=self._gripper,
            mode=mode,
            collision=bool(collision) or mode_code == NovaMode.COLLISION,
            message=message,
            device_ns=int(p["run_time"]) * 1_000_000,  # the controller's RunTime (ms): when it measured
            extra={"robot_mode": mode_code, "safety_state": safety & 0xFF, "current_command_id":
                   int(p["current_command_id"]), "controller_ms": int(p["time_stamp"])},
        )

    def send(self, target: ApprovedTarget) -> None:
        """Stream ServoJ to the target (t = its duration unless nova.servo_t_s is set), then the gripper output."""
        target = check_target(target, self.arm, "NovaDriver")
        self.lifecycle.require("send", Stage.ENABLED)
        t = self.config.servo_t_s if self.config.servo_t_s is not None else target.duration
        self._replies()
        try:
            self._dashboard.servo_j_nowait(joints_to_deg(target.q), t, self.config.aheadtime, self.config.gain)
            closed = target.gripper < 0.5
            if self.config.gripper_tool_do and closed != self._gripper_closed:
                self._dashboard.tool_do(self.config.gripper_tool_do, closed, wait=False)
                self._gripper_closed = closed
                self._gripper = 0.0 if closed else 1.0
        except DriverFault:
            self.lifecycle.to(Stage.FAULT)  # lost link: the controller stops when its client goes
            raise

    def _replies(self) -> None:
        """Raise what the streamed commands' replies said since the last tick (a refusal, a silent controller)."""
        try:
            self._dashboard.check()
        except ProtocolError as err:
            if err.error_id in _REFUSALS_THAT_MEAN_FAULT and self.lifecycle.stage is Stage.ENABLED:
                self.lifecycle.to(Stage.FAULT)
            raise
        except DriverFault:
            if self.lifecycle.stage is Stage.ENABLED:
                self.lifecycle.to(Stage.FAULT)
            raise

    def stop(self) -> None:
        """Stop() on the controller (reconnecting first if the dashboard was lost): the arm decelerates and holds."""
        self.lifecycle.require("stop", Stage.ENABLED, Stage.CONNECTED, Stage.FAULT)
        self._dashboard.stop()

    def estop(self) -> None:
        """EmergencyStop(1): the controller halts and refuses motion until released by clear_fault()."""
        if self.lifecycle.stage in (Stage.DISCONNECTED, Stage.CLOSED):
            return
        self._dashboard.emergency_stop(True)
        self._software_estop = True
        self.lifecycle.to(Stage.FAULT)

    def clear_fault(self) -> None:
        """Release our own e-stop, ClearError, and wait until feedback shows no fault (a pressed button stays)."""
        self.lifecycle.require("clear_fault", Stage.FAULT, Stage.CONNECTED)
        self._dashboard.ensure_connected()
        if self._software_estop:
            self._dashboard.emergency_stop(False)
            self._software_estop = False
        self._dashboard.clear_error()
        try:
            self._wait_for(lambda p: to_robot_mode(int(p["robot_mode"]), int(p["safety_state"]),
                                                   int(p["collision_state"])) not in _FAULT_MODES,
                           self.config.enable_timeout_s, "the fault to clear")
        except DriverFault:
            raise DriverFault(f"the controller is still faulted after ClearError ({self._describe()}); release the "
                              "emergency stop / resolve the alarm on the controller, then clear_fault() again") from None
        self.lifecycle.to(Stage.CONNECTED)

    # --- helpers -------------------------------------------------------------------------------------------------
    def _latest_packet(self) -> tuple[int, int]:
        seq, stamp = self.feedback.copy_latest(self._raw)
        if seq == 0:
            raise DriverFault(f"no feedback packet yet from {self.config.host}:{self.config.feedback_port}")
        return seq, stamp

    def _mode_code(self) -> int:
        return int(self._packet["robot_mode"])

    def _describe(self) -> str:
        p = self._packet
        return describe(self._mode_code(), int(p["safety_state"]), int(p["collision_state"]))

    def _wait_for(self, condition, timeout_s: float, what: str) -> None:
        """Wait on fresh feedback until `condition(packet)` holds; DriverFault naming `what` on timeout."""
        deadline = time.monotonic() + timeout_s
        seq, _ = self.feedback.latest_seq()
        while True:
            if seq:
                self.feedback.copy_latest(self._raw)
                if condition(self._packet):
                    return
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise DriverFault(f"timed out after {timeout_s} s waiting for {what}"
                                  + (f"; controller: {self._describe()}" if seq else "; no feedback at all"))
            seq, _ = self.feedback.wait_newer(seq, min(remaining, 0.1))

    def _close_sockets(self) -> None:
        self.feedback.close()
        self._dashboard.close()
