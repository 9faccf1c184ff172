"""NovaController: the emulated controller - the twin in real time, the dashboard, the 125 Hz feedback stream.

One cycle thread owns time: every 8 ms of wall clock it advances the physics by exactly one period, updates the
controller state (power/enable timers, queue motions, collision detection, the e-stop power-off rule), and sends
one packet to every feedback client. The dashboard thread runs commands under the same lock. Test hooks
(`controller.hooks`) are a separate API, not protocol commands.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from drivers.dobot import feedback
from sim.nova_controller.arm import EmulatedArm
from sim.nova_controller.commands import CommandHandler
from sim.nova_controller.hooks import ControllerHooks
from sim.nova_controller.servers import DashboardServer, FeedbackServer
from sim.nova_controller.state import ControllerState
from sim.nova_controller.timing import ServoTimer
from sim.twin import Twin, TwinConfig
from stack.description import ARM_NAMES, arm_spec
from stack.core import defaults
from stack.core.settings import require

ESTOP_POWER_OFF_S = 0.5  # an arm still moving this long after an e-stop loses power


@dataclass(frozen=True)
class ControllerConfig:
    arm: str = "nova5"
    host: str = defaults.EMULATOR_HOST  # loopback
    dashboard_port: int = defaults.DASHBOARD_PORT  # 29999; 0 = any free port (tests)
    feedback_port: int = defaults.FEEDBACK_PORT  # 30004
    period_s: float = 0.008  # feedback period; physics advances this much per cycle
    power_on_s: float = 10.0  # PowerOn until the arm is ready (the real controller needs about 10 s)
    enable_s: float = 0.5  # EnableRobot until ENABLE (brakes released)
    start_powered: bool = True
    # Test-only: physics advances one period per accepted ServoJ instead of with the wall clock, so a run through
    # the protocol can be compared with the direct twin exactly, whatever the machine's load. Not how a Nova works.
    lockstep: bool = False
    # Test mode: every reply and every feedback packet in two TCP segments, Nagle on (a controller that does this
    # costs a client that waits for each reply ~40 ms per command; the driver must not wait).
    split_segments: bool = False
    dashboard_idle_timeout_s: float = 60.0  # a dashboard client silent this long loses the single-client slot
    twin: TwinConfig = field(default_factory=TwinConfig)

    def __post_init__(self):
        require(self.arm in ARM_NAMES, "controller.arm", f"unknown arm {self.arm!r}", f"use one of {ARM_NAMES}")
        for name, port in (("dashboard_port", self.dashboard_port), ("feedback_port", self.feedback_port)):
            require(0 <= port < 65536, f"controller.{name}", f"must be in [0, 65535], got {port}",
                    "use 29999 / 30004, or 0 for a free port")
        steps = self.period_s / self.twin.physics_dt
        require(self.period_s > 0 and abs(steps - round(steps)) < 1e-6, "controller.period_s",
                f"must be a whole number of physics steps ({self.twin.physics_dt} s), got {self.period_s}",
                "use 0.008")
        require(0 <= self.power_on_s <= 60, "controller.power_on_s", f"must be in [0, 60] s, got {self.power_on_s}",
                "use 10 (the real controller) or less in tests")
        require(0 <= self.enable_s <= 10, "controller.enable_s", f"must be in [0, 10] s, got {self.enable_s}",
                "use 0.5")
        require(0 < self.dashboard_idle_timeout_s <= 3600, "controller.dashboard_idle_timeout_s",
                f"must be in (0, 3600] s, got {self.dashboard_idle_timeout_s}", "use 60")


class NovaController:
    """Start with `start()` (or `with`), read `dashboard_port` / `feedback_port`, end with `stop()`."""

    def __init__(self, config: ControllerConfig = ControllerConfig(), twin: Twin | None = None):
        self.config = config
        self.spec = arm_spec(config.arm)
        self.arm = EmulatedArm(self.spec, config.twin, twin)
        self.physics_observers: list[Callable[[], None]] = []  # run under the lock after each period (a task judge)
        self.state = ControllerState(powered=config.start_powered)
        self.lock = threading.Lock()
        self.handler = CommandHandler(self.state, self.arm, time.monotonic, config.power_on_s, config.enable_s)
        self.hooks = ControllerHooks(self)
        self.servo_timer = ServoTimer()
        self.commands_seen: dict[str, int] = {}
        self.servoj_log: deque[tuple[int, bool]] = deque(maxlen=1 << 16)  # (arrival ns, accepted) of every ServoJ
        self.late_cycles = 0
        self.packet = feedback.new_packet()
        self.packet["cr_robot_type"] = self.spec.robot_type_code
        self.packet["joint_modes"] = 8  # position mode
        self.packet["v_robot"] = 48.0
        self.dashboard = DashboardServer(config.host, config.dashboard_port, self._on_command, self._on_client_lost,
                                         config.dashboard_idle_timeout_s, config.split_segments)
        self.feedback = FeedbackServer(config.host, config.feedback_port, config.split_segments)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="nova-controller-cycle", daemon=True)
        self._had_contact = False
        self._cycles = 0
        self.lockstep_trajectory: list[np.ndarray] = []  # lockstep only: joint positions after each ServoJ's period

    @property
    def dashboard_port(self) -> int:
        return self.dashboard.port

    @property
    def feedback_port(self) -> int:
        return self.feedback.port

    def start(self) -> "NovaController":
        self.feedback.start()
        self.dashboard.start()
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        self.dashboard.stop()
        self.feedback.stop()

    def __enter__(self) -> "NovaController":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # --- dashboard -----------------------------------------------------------------------------------------------
    def _on_command(self, text: str) -> str:
        with self.lock:
            outcome = self.handler.handle(text)
            key = text.partition("(")[0].strip().lower()
            self.commands_seen[key] = self.commands_seen.get(key, 0) + 1
            if key == "servoj":
                self.servoj_log.append((time.monotonic_ns(), outcome.servo))
            if outcome.servo:
                self.servo_timer.servo_received(time.monotonic_ns())
                if self.config.lockstep:
                    self._physics(self.arm.time + self.config.period_s)
                    self.lockstep_trajectory.append(self.arm.twin.joint_positions())
            elif key in ("stop", "disablerobot", "emergencystop"):
                self.servo_timer.stream_ended()
            if outcome.wait is None:
                return outcome.reply
        deadline = time.monotonic() + outcome.timeout_s
        while time.monotonic() < deadline and not self._stop.is_set():
            with self.lock:
                result = outcome.wait()
            if result is not None:
                return outcome.final(result)
            time.sleep(0.002)
        return outcome.final(-1)

    def _on_client_lost(self) -> None:
        """The controller stops the arm when its dashboard client goes (no one is left to stream or stop it)."""
        with self.lock:
            self.arm.hold()
            self.state.paused = False
            self.servo_timer.stream_ended()

    # --- the cycle -----------------------------------------------------------------------------------------------
    def _run(self) -> None:
        period_ns = round(self.config.period_s * 1e9)
        start, k = time.monotonic_ns(), 0
        while not self._stop.is_set():
            k += 1
            delay = start + k * period_ns - time.monotonic_ns()
            if delay > 0:
                self._stop.wait(delay / 1e9)
            elif delay < -period_ns:
                self.late_cycles += 1
                if delay < -100 * period_ns:  # far behind (the process was suspended): drop the backlog
                    start = time.monotonic_ns() - k * period_ns
            self._cycles = k
            with self.lock:
                self.hooks.apply_pending()
                self._timers(time.monotonic())
                if not self.config.lockstep:
                    self._physics(self.arm.time + self.config.period_s)
                data = self._packet_bytes()
            data = self.hooks.feedback_filter(data)
            if data:
                self.servo_timer.packet_sent(time.monotonic_ns())
                self.feedback.broadcast(data)

    def _timers(self, now: float) -> None:
        """Wall-clock timers: PowerOn and EnableRobot completing, the e-stop power-off rule."""
        state = self.state
        if state.powering_until is not None and now >= state.powering_until:
            state.powered, state.powering_until = True, None
        if state.enabling_until is not None and now >= state.enabling_until:
            state.enabled, state.enabling_until = True, None
            self.arm.servo_on()
        if state.estop_since is not None and now - state.estop_since >= ESTOP_POWER_OFF_S:
            if state.moving and state.powered:
                state.powered = False
                state.error = "powered off: the arm had not stopped 500 ms after the e-stop"
            state.estop_since = None

    def _physics(self, t: float) -> None:
        """Physics to sim time `t` (one period on), then what the controller sees in it: queue, motion, contact."""
        state, arm = self.state, self.arm
        arm.step_to(t, self.config.period_s, run_queue=state.enabled and not state.paused and not state.in_error)
        state.running = bool(arm.queue)
        move_id = arm.current_move_id()
        if move_id is not None:
            state.current_command_id = move_id
        state.moving = arm.moving()
        contact = arm.in_collision()
        if contact and not self._had_contact and state.enabled and not state.in_error:
            self.collide()
        self._had_contact = contact
        for observer in self.physics_observers:
            observer()

    def collide(self) -> None:
        """Collision detection fired (or a test injected it): halt, COLLISION mode until ClearError."""
        self.state.collision = True
        self.state.paused = False
        self.arm.hold()
        self.servo_timer.stream_ended()

    def _packet_bytes(self) -> bytes:
        state, p = self.state, self.packet
        p["robot_mode"] = int(state.mode())
        p["time_stamp"] = time.time_ns() // 1_000_000
        # ms: 8 per cycle, so a gap shows a loss; in lockstep the physics' own time (it advances per ServoJ there)
        p["run_time"] = round(self.arm.time * 1000) if self.config.lockstep \
            else self._cycles * round(self.config.period_s * 1000)
        p["speed_scaling"] = state.speed_factor / 100.0
        self.arm.fill_motion(p)
        if self.hooks.nan_joints:
            p["q_actual"][2] = float("nan")
        p["enable_status"] = int(state.enabled)
        p["brake_status"] = 0b111111 if state.enabled else 0  # bit set = brake released; bit5 J1 ... bit0 J6
        p["running_status"] = int(state.running or state.moving)
        p["error_status"] = int(state.in_error)
        p["collision_state"] = int(state.collision)
        p["current_command_id"] = state.current_command_id
        p["load"] = state.load_kg
        p["center_x"], p["center_y"], p["center_z"] = state.center_mm
        p["auto_manual_mode"] = 2 if state.tcp_mode else 1
        p["run_queued_cmd"] = int(state.running)
        p["pause_cmd_flag"] = int(state.paused)
        p["velocity_ratio"] = state.speed_factor
        p["safety_state"] = state.safety_byte()
        return p.tobytes()

    # --- for tests and the benchmark -----------------------------------------------------------------------------
    def joint_positions(self) -> np.ndarray:
        with self.lock:
            return self.arm.twin.joint_positions()

    def joint_velocities(self) -> np.ndarray:
        with self.lock:
            return self.arm.twin.joint_velocities()
