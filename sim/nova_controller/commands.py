"""The dashboard commands the emulated controller understands, with the real controller's refusals.

Order of checks for every command: TCP control mode ("Control Mode Is Not Tcp"), unknown name (-10000), the state
(-3 e-stop pressed, -2 error/collision, -4 powered off; only ClearError, GetErrorID, EmergencyStop, RobotMode and
Stop pass in those states, PowerOn too when powered off), then the parameters (-20000 count, -3000n/-4000n type/range
of required parameter n, -5000n/-6000n of optional parameter n). Called with the controller's lock held.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from drivers.dobot import error_ids as E
from drivers.dobot.commands import Command, joints_from_deg, joints_to_deg, parse_command, parse_list
from drivers.dobot.config import AHEADTIME_RANGE, GAIN_RANGE, SERVO_T_RANGE
from drivers.dobot.replies import NOT_TCP, format_reply
from sim.nova_controller.arm import EmulatedArm, QueuedMove
from sim.nova_controller.state import ControllerState

ALLOWED_IN_ERROR = frozenset({"clearerror", "geterrorid", "emergencystop", "robotmode", "stop"})
GRIPPER_DO = 1  # the emulated gripper hangs on tool output 1: on = closed


@dataclass(frozen=True)
class Outcome:
    """A reply now, or (EnableRobot, PowerOn) once `wait()` returns an ErrorID (None: not yet); -1 on timeout."""

    reply: str
    wait: Callable[[], int | None] | None = None
    timeout_s: float = 0.0
    echo: str = ""
    servo: bool = False  # a ServoJ was accepted (the benchmark times these)

    def final(self, error_id: int) -> str:
        return format_reply(error_id, "", self.echo)


class BadParameter(Exception):
    def __init__(self, error_id: int):
        self.error_id = error_id


def _number(text: str, error_id: int) -> float:
    try:
        value = float(text)
    except ValueError:
        raise BadParameter(error_id) from None
    if not math.isfinite(value):
        raise BadParameter(error_id)
    return value


def _integer(text: str, error_id: int) -> int:
    value = _number(text, error_id)
    if value != int(value):
        raise BadParameter(error_id)
    return int(value)


def _in_range(value: float, low: float, high: float, error_id: int) -> float:
    if not low <= value <= high:
        raise BadParameter(error_id)
    return value


def _count(cmd: Command, args: tuple[int, ...], options: frozenset[str] = frozenset()) -> None:
    if len(cmd.args) not in args or any(key not in options for key, _ in cmd.options):
        raise BadParameter(E.WRONG_PARAMETER_COUNT)
    if len({key for key, _ in cmd.options}) != len(cmd.options):
        raise BadParameter(E.WRONG_PARAMETER_COUNT)


class CommandHandler:
    def __init__(self, state: ControllerState, arm: EmulatedArm, now: Callable[[], float],
                 power_on_s: float, enable_s: float):
        self.state, self.arm, self.now = state, arm, now
        self.power_on_s, self.enable_s = power_on_s, enable_s
        self.q_low_deg = joints_to_deg(arm.arm.q_min) - 1e-6
        self.q_high_deg = joints_to_deg(arm.arm.q_max) + 1e-6
        self._handlers = {name[4:]: getattr(self, name) for name in dir(self) if name.startswith("_do_")}

    def handle(self, text: str) -> Outcome:
        cmd = parse_command(text)
        state = self.state
        if not state.tcp_mode and (cmd is None or cmd.key != "requestcontrol"):
            return Outcome(NOT_TCP + ";")
        if cmd is None or cmd.key not in self._handlers:
            return Outcome(format_reply(E.UNKNOWN_COMMAND, "", text.strip()))
        refusal = self._state_refusal(cmd.key)
        if refusal:
            return Outcome(format_reply(refusal, "", cmd.text))
        try:
            result = self._handlers[cmd.key](cmd)
        except BadParameter as bad:
            return Outcome(format_reply(bad.error_id, "", cmd.text))
        if isinstance(result, Outcome):
            return result
        error_id, values = result
        return Outcome(format_reply(error_id, values, cmd.text), servo=cmd.key == "servoj" and error_id == E.OK)

    def _state_refusal(self, key: str) -> int:
        state = self.state
        if state.estopped and key not in ALLOWED_IN_ERROR:
            return E.ESTOP_PRESSED
        if state.in_error and key not in ALLOWED_IN_ERROR:
            return E.IN_ERROR_STATE
        if not state.powered and key not in ALLOWED_IN_ERROR | {"poweron"}:
            return E.POWERED_OFF
        return E.OK

    # --- power and enable ----------------------------------------------------------------------------------------
    def _do_poweron(self, cmd: Command):
        _count(cmd, (0,))
        state = self.state
        if not state.powered and state.powering_until is None:
            state.powering_until = self.now() + self.power_on_s
        return Outcome("", wait=lambda: E.OK if state.powered else None, timeout_s=self.power_on_s + 5.0,
                       echo=cmd.text)

    def _do_enablerobot(self, cmd: Command):
        if len(cmd.args) not in (0, 1, 4, 5) or cmd.options:
            raise BadParameter(E.WRONG_PARAMETER_COUNT)
        values = [_number(a, E.parameter_error(E.OPTIONAL_TYPE, i + 1)) for i, a in enumerate(cmd.args)]
        state = self.state
        if values:
            state.load_kg = _in_range(values[0], 0.0, self.arm.arm.payload_kg,
                                      E.parameter_error(E.OPTIONAL_RANGE, 1))
        if len(values) >= 4:
            state.center_mm = (values[1], values[2], values[3])
        if len(values) == 5 and values[4] not in (0.0, 1.0):
            raise BadParameter(E.parameter_error(E.OPTIONAL_RANGE, 5))
        if not state.enabled and state.enabling_until is None:
            state.enabling_until = self.now() + self.enable_s
        def enabled() -> int | None:
            if state.estopped:
                return E.ESTOP_PRESSED
            if state.in_error:
                return E.IN_ERROR_STATE
            return E.OK if state.enabled else None

        return Outcome("", wait=enabled, timeout_s=self.enable_s + 5.0, echo=cmd.text)

    def _do_disablerobot(self, cmd: Command):
        _count(cmd, (0,))
        self.state.enabled, self.state.enabling_until, self.state.paused = False, None, False
        self.arm.hold()
        return E.OK, ""

    def _do_clearerror(self, cmd: Command):
        _count(cmd, (0,))
        self.state.clear_error()
        return E.OK, ""

    def _do_requestcontrol(self, cmd: Command):
        _count(cmd, (0,))
        state = self.state
        if state.powered and (state.enabled or state.paused):
            return E.EXECUTION_FAILED, ""  # only unpowered, or disabled and not paused
        state.tcp_mode = True
        return E.OK, ""

    # --- stops ---------------------------------------------------------------------------------------------------
    def _do_emergencystop(self, cmd: Command):
        _count(cmd, (1,))
        pressed = _integer(cmd.args[0], E.parameter_error(E.REQUIRED_TYPE, 1))
        _in_range(pressed, 0, 1, E.parameter_error(E.REQUIRED_RANGE, 1))
        state = self.state
        if pressed:
            press_estop(state, self.arm, self.now(), button=False)
        else:
            state.estop_command = False
        return E.OK, ""

    def _do_stop(self, cmd: Command):
        _count(cmd, (0,))
        self.state.paused = False
        self.arm.hold()
        return E.OK, ""

    def _do_pause(self, cmd: Command):
        _count(cmd, (0,))
        if self.state.enabled and self.arm.queue:
            self.state.paused = True
            self.arm.freeze()
        return E.OK, ""

    def _do_continue(self, cmd: Command):
        _count(cmd, (0,))
        if self.state.paused:
            self.state.paused = False
            self.arm.restart_move()
        return E.OK, ""

    # --- settings and queries ------------------------------------------------------------------------------------
    def _do_speedfactor(self, cmd: Command):
        _count(cmd, (1,))
        ratio = _integer(cmd.args[0], E.parameter_error(E.REQUIRED_TYPE, 1))
        self.state.speed_factor = int(_in_range(ratio, 1, 100, E.parameter_error(E.REQUIRED_RANGE, 1)))
        return E.OK, ""

    def _do_robotmode(self, cmd: Command):
        _count(cmd, (0,))
        return E.OK, [int(self.state.mode())]

    def _do_geterrorid(self, cmd: Command):
        _count(cmd, (0,))
        return E.OK, "[" + ",".join(["[]"] * 7) + "]"  # controller, J1..J6: DOBOT alarm codes are not emulated

    def _do_getangle(self, cmd: Command):
        _count(cmd, (0,))
        return E.OK, joints_to_deg(self.arm.twin.joint_positions())

    def _do_getpose(self, cmd: Command):
        _count(cmd, (0,), frozenset({"user", "tool"}))
        for i, (key, value) in enumerate(cmd.options):
            n = 1 if key == "user" else 2
            if _integer(value, E.parameter_error(E.OPTIONAL_TYPE, n)) != 0:
                raise BadParameter(E.parameter_error(E.OPTIONAL_RANGE, n))  # only the base and flange frames
        return E.OK, self.arm.flange_pose_mm_deg()

    # --- motion --------------------------------------------------------------------------------------------------
    def _joints(self, texts: list[str] | tuple[str, ...], type_base: int, range_base: int) -> np.ndarray:
        q = np.array([_number(t, E.parameter_error(type_base, i + 1)) for i, t in enumerate(texts)])
        for i, value in enumerate(q):
            _in_range(value, self.q_low_deg[i], self.q_high_deg[i], E.parameter_error(range_base, i + 1))
        return q

    def _motion_refusal(self) -> int:
        state = self.state
        if not state.enabled:
            return E.EXECUTION_FAILED
        return E.OK

    def _do_servoj(self, cmd: Command):
        _count(cmd, (6,), frozenset({"t", "aheadtime", "gain"}))
        q_deg = self._joints(cmd.args, E.REQUIRED_TYPE, E.REQUIRED_RANGE)
        options = dict(cmd.options)
        t = 0.1
        for n, (key, (low, high)) in enumerate((("t", SERVO_T_RANGE), ("aheadtime", AHEADTIME_RANGE),
                                                 ("gain", GAIN_RANGE)), start=1):
            if key in options:
                value = _number(options[key], E.parameter_error(E.OPTIONAL_TYPE, n))
                _in_range(value, low, high, E.parameter_error(E.OPTIONAL_RANGE, n))
                if key == "t":
                    t = value
        if self._motion_refusal():
            return self._motion_refusal(), ""
        if self.state.running or self.state.paused:
            return E.IN_ERROR_STATE, ""  # still RUNNING a queue motion: wait for ENABLE
        command_id = self.state.next_command_id()
        self.state.current_command_id = command_id
        self.arm.servo(joints_from_deg(q_deg), t)  # aheadtime and gain are checked, not modelled by the twin
        return E.OK, [command_id]

    def _do_movj(self, cmd: Command):
        if cmd.args or not cmd.options or cmd.options[0][0] not in ("joint", "pose"):
            raise BadParameter(E.WRONG_PARAMETER_COUNT)
        kind, target = cmd.options[0]
        names = ("user", "tool", "a", "v", "cp")
        rest = cmd.options[1:]
        if any(key not in names for key, _ in rest) or len({k for k, _ in rest}) != len(rest):
            raise BadParameter(E.WRONG_PARAMETER_COUNT)
        try:
            texts = parse_list(target)
        except ValueError:
            raise BadParameter(E.parameter_error(E.REQUIRED_TYPE, 1)) from None
        if len(texts) != 6:
            raise BadParameter(E.parameter_error(E.REQUIRED_TYPE, 1))
        speed = {"a": 100.0, "v": 100.0}
        for key, value in rest:
            n = names.index(key) + 1
            number = _number(value, E.parameter_error(E.OPTIONAL_TYPE, n))
            low, high = (0, 0) if key in ("user", "tool") else (0, 100) if key == "cp" else (1, 100)
            _in_range(number, low, high, E.parameter_error(E.OPTIONAL_RANGE, n))
            speed[key] = number
        if kind == "pose":
            for i, text in enumerate(texts):
                _number(text, E.parameter_error(E.REQUIRED_TYPE, 1))
            return E.EXECUTION_FAILED, ""  # Cartesian targets need IK: not emulated
        q_deg = np.array([_number(t, E.parameter_error(E.REQUIRED_TYPE, 1)) for t in texts])
        if np.any(q_deg < self.q_low_deg) or np.any(q_deg > self.q_high_deg):
            raise BadParameter(E.parameter_error(E.REQUIRED_RANGE, 1))
        if self._motion_refusal():
            return self._motion_refusal(), ""
        command_id = self.state.next_command_id()
        fraction = min(speed["a"], speed["v"]) / 100.0 * self.state.speed_factor / 100.0
        if not self.arm.queue_move(QueuedMove(command_id, joints_from_deg(q_deg), fraction)):
            self.state.last_command_id -= 1
            return E.EXECUTION_FAILED, ""  # the queue holds 64 commands
        self.state.running = True
        return E.OK, [command_id]

    def _do_tooldoinstant(self, cmd: Command):
        _count(cmd, (2,))
        index = _integer(cmd.args[0], E.parameter_error(E.REQUIRED_TYPE, 1))
        _in_range(index, 1, 2, E.parameter_error(E.REQUIRED_RANGE, 1))
        on = _integer(cmd.args[1], E.parameter_error(E.REQUIRED_TYPE, 2))
        _in_range(on, 0, 1, E.parameter_error(E.REQUIRED_RANGE, 2))
        self.state.tool_do[index - 1] = on
        if index == GRIPPER_DO:
            self.arm.set_gripper(0.0 if on else 1.0)
        return E.OK, ""


def press_estop(state: ControllerState, arm: EmulatedArm, now: float, button: bool) -> None:
    """The e-stop (the button, or EmergencyStop(1)): halt now, servo off, latch the alarm until ClearError."""
    if button:
        state.estop_button = True
    else:
        state.estop_command = True
    if state.estop_since is None:
        state.estop_since = now
    state.error = "emergency stop"
    state.enabled, state.enabling_until, state.paused = False, None, False
    arm.hold()
