"""CanDriver: an arm of six CiA 402 joint modules in cyclic synchronous position mode, behind the Driver protocol.

connect: NMT reset communication, every node's boot-up within can.boot_timeout_s, SDO configuration (CSP, the
interpolation period, heartbeat, PDO mapping: RPDO1 = controlword + target position, TPDO1 = statusword + position
actual, TPDO2 = statusword + velocity actual, all synchronous), NMT start. enable: the CiA 402 state machine per node
(0x06 ready to switch on, 0x07 switched on, 0x0F operation enabled) from a target equal to the measured position.
Each tick the loop's clock (drivers.can.sync_clock) sends SYNC and waits for the TPDOs; `send` writes one RPDO per
node, applied at the next SYNC. A node whose heartbeat stops for can.heartbeat_timeout_s, a fault bit, bus-off or a
failed send ends streaming (DriverFault, or a faulted RobotState) so the supervisor stops the arm.
"""

from __future__ import annotations

import time

import numpy as np

from drivers.can import bringup, cia402
from drivers.can.cia402 import Controlword, DriveState, drive_state
from drivers.can.config import CanConfig
from drivers.can.link import CanLink
from drivers.can.sdo import NodeSdo
from drivers.lifecycle import Lifecycle, Stage
from drivers.guard import check_target
from safety.approval import ApprovedTarget
from stack.core.errors import ConfigError, DriverFault
from stack.core.state import RobotMode, RobotState
from stack.description import ArmSpec

_STATE_OF: dict[int, DriveState] = {}  # statusword -> drive_state(statusword), filled as words are seen


def _drive_state(word: int) -> DriveState:
    state = _STATE_OF.get(word)
    if state is None:
        state = _STATE_OF[word] = drive_state(word)
    return state


def interpolation_period(period_s: float) -> tuple[int, int]:
    """(value, index) of 0x60C2 with value * 10^index = period_s exactly enough, value an UNSIGNED8."""
    for index in (-3, -4, -5, -2):
        value = period_s / 10.0 ** index
        if 1 <= round(value) <= 255 and abs(round(value) - value) < 1e-6 * max(1.0, value):
            return round(value), index
    raise ConfigError("loop.servo_rate_hz", f"the period {period_s} s has no CiA 402 interpolation period "
                      "(0x60C2: 1..255 x 10^index s)", "use a rate such as 125, 250, 500 or 1000 Hz")


class CanDriver:
    def __init__(self, arm: ArmSpec, config: CanConfig = CanConfig(), servo_period_s: float = 0.002):
        self.arm, self.config, self.arm_name = arm, config, arm.name
        self.period_s = servo_period_s
        self.ip_value, self.ip_index = interpolation_period(servo_period_s)
        self.scales = config.joints
        self._per_rad = np.array([s.counts_per_rad for s in self.scales])
        self._offset = np.array([s.offset_rad for s in self.scales])
        self._per_rad_list, self._offset_list = self._per_rad.tolist(), self._offset.tolist()  # send's scalar math
        self.lifecycle = Lifecycle(f"CanDriver({config.interface}:{config.channel})")
        self.link = CanLink(config)
        self.sdo: list[NodeSdo] = []
        self.n = len(config.all_ids)  # 6 joints (+ the gripper's module)
        self._targets = np.zeros(self.n, dtype=np.int64)  # counts of the last RPDO per node
        self._gripper = 1.0  # the last commanded opening (reported as measured when there is no gripper module)
        self._quick_stopped = False  # estop() sent: ESTOP until clear_fault, even before the TPDOs show it
        self.seq = 0
        self.stamp_ns = 0
        self._t0 = time.monotonic_ns()
        self._close_after: list = []  # things that live as long as the bus (the virtual nodes): closed after it

    # --- lifecycle ---------------------------------------------------------------------------------------------
    def connect(self) -> None:
        self.lifecycle.require("connect", Stage.DISCONNECTED)
        try:
            self.link.open()
            self.sdo = [NodeSdo(node, self.config.axis_name(j), self.config.sdo_timeout_s)
                        for j, node in enumerate(self.link.nodes)]
            bringup.boot(self.link, self.config)
            for sdo in self.sdo:
                bringup.configure(sdo, self.config, self.ip_value, self.ip_index)
            self.link.network.nmt.send_command(0x01)  # NMT start, all nodes: PDOs flow
            bringup.wait_operational(self.link, self.config)
            self._read_by_sdo()
        except BaseException:
            self.close()
            raise
        self.lifecycle.to(Stage.CONNECTED)

    def enable(self) -> None:
        """Walk every node to operation enabled, holding where it stands (target = actual position first)."""
        self.lifecycle.require("enable", Stage.CONNECTED)
        self._check_link()
        self._read_by_sdo()
        faulted = [j for j in range(self.n) if drive_state(int(self.link.statusword[j])) is DriveState.FAULT]
        if faulted:
            raise DriverFault(f"cannot enable: {self._fault_words_for(faulted)}; call clear_fault()")
        for j, sdo in enumerate(self.sdo):
            counts = int(self.link.position[j])
            sdo.write(cia402.TARGET_POSITION, 0, "i32", counts, "target position")
            self._targets[j] = counts
        for word, state in ((Controlword.SHUTDOWN, DriveState.READY_TO_SWITCH_ON),
                            (Controlword.SWITCH_ON, DriveState.SWITCHED_ON),
                            (Controlword.ENABLE_OPERATION, DriveState.OPERATION_ENABLED)):
            self._command_all(word, state)
        self.lifecycle.to(Stage.ENABLED)

    def disable(self) -> None:
        self.lifecycle.require("disable", Stage.ENABLED, Stage.CONNECTED)
        if self.lifecycle.stage is Stage.ENABLED:
            self._command_all(Controlword.SWITCH_ON, DriveState.SWITCHED_ON)  # disable operation
            self._command_all(Controlword.SHUTDOWN, DriveState.READY_TO_SWITCH_ON)
        self.lifecycle.to(Stage.CONNECTED)

    def close(self) -> None:
        if self.lifecycle.stage is Stage.ENABLED:
            try:
                self.link.network.nmt.send_command(0x80)  # pre-operational: PDOs stop, drives hold their target
            except Exception:  # noqa: BLE001 - the bus is already gone; the drives hold on their own
                pass
        self.link.close()
        for thing in self._close_after:
            thing.close()
        self._close_after.clear()
        self.lifecycle.to(Stage.CLOSED)

    def close_with(self, thing) -> None:
        """Close `thing` (anything with close()) when this driver closes, after the bus."""
        self._close_after.append(thing)

    def __enter__(self) -> "CanDriver":
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- the servo thread's calls ------------------------------------------------------------------------------
    def sync(self, timeout_s: float) -> bool:
        """One SYNC and its TPDOs (the loop clock calls this at each tick's start); False: not all arrived."""
        self.lifecycle.require("sync", Stage.CONNECTED, Stage.ENABLED, Stage.FAULT)
        fresh = self.link.sync(timeout_s)
        if fresh:
            self.seq += 1
            self.stamp_ns = self._now_ns()
        return fresh

    def read_state(self) -> RobotState:
        self.lifecycle.require("read_state", Stage.CONNECTED, Stage.ENABLED, Stage.FAULT)
        self._check_link()
        link = self.link
        words = link.statusword.tolist()
        states = [_drive_state(sw) for sw in words]
        q = link.position[:6] / self._per_rad + self._offset
        dq = link.velocity[:6] / self._per_rad
        gripper = self._gripper
        if self.n == 7:  # the gripper module's position is the opening
            gripper = min(max(float(link.position[6]) / self.config.gripper_counts, 0.0), 1.0)
        mode, message = RobotMode.DISABLED, ""
        faulted = [j for j, s in enumerate(states) if s in (DriveState.FAULT, DriveState.FAULT_REACTION_ACTIVE)]
        if faulted:
            mode, message = RobotMode.ERROR, self._fault_words_for(faulted)
        elif any(s is DriveState.QUICK_STOP_ACTIVE for s in states):
            mode, message = RobotMode.ESTOP, "quick stop active on " + ", ".join(
                self.config.axis_name(j) for j, s in enumerate(states) if s is DriveState.QUICK_STOP_ACTIVE)
        elif self.lifecycle.stage is Stage.ENABLED and all(s is DriveState.OPERATION_ENABLED for s in states):
            mode = RobotMode.ENABLED
        elif self.lifecycle.stage is Stage.ENABLED:
            mode, message = RobotMode.ERROR, "a drive left operation enabled: " + ", ".join(
                f"{self.config.axis_name(j)} {s.value}" for j, s in enumerate(states)
                if s is not DriveState.OPERATION_ENABLED)
        if self._quick_stopped and mode in (RobotMode.DISABLED, RobotMode.ENABLED):
            mode, message = RobotMode.ESTOP, "quick stop sent; the drives' status has not shown it yet"
        if mode in (RobotMode.ERROR, RobotMode.ESTOP) and self.lifecycle.stage is Stage.ENABLED:
            self.lifecycle.to(Stage.FAULT)
        latest = link.emergencies[-1] if link.emergencies else None
        return RobotState(stamp_ns=self.stamp_ns, seq=self.seq, q=q, dq=dq, gripper=gripper, mode=mode,
                          message=message, extra={"statusword": words, "emcy": str(latest) if latest else ""})

    def send(self, target: ApprovedTarget) -> None:
        """One RPDO per node: controlword 0x0F and the target in counts, applied by the drives at the next SYNC."""
        target = check_target(target, self.arm, "CanDriver")
        self.lifecycle.require("send", Stage.ENABLED)
        # Python floats: the same IEEE steps as numpy's (q - offset) * per_rad and round-half-even, without ~10
        # numpy calls on a 6-vector.
        counts = [round((q - o) * k) for q, o, k in zip(target.q.tolist(), self._offset_list, self._per_rad_list)]
        if self.n == 7:
            counts.append(round(min(max(target.gripper, 0.0), 1.0) * self.config.gripper_counts))
        try:
            for j, value in enumerate(counts):
                self.link.send_rpdo(j, Controlword.ENABLE_OPERATION, value)
        except DriverFault:
            self.lifecycle.to(Stage.FAULT)
            raise
        self._targets[:] = counts
        self._gripper = target.gripper

    def stop(self) -> None:
        """Hold: every drive gets its last target again (applied at the next SYNC). A CSP drive holds its last target
        when no new one comes, and a real one faults on its own when SYNC stops (sync-loss monitoring)."""
        self.lifecycle.require("stop", Stage.ENABLED, Stage.CONNECTED, Stage.FAULT)
        if self.lifecycle.stage is not Stage.ENABLED:
            return  # not streaming: the drives hold their last target already (or are faulted and braked)
        for j in range(self.n):
            self.link.send_rpdo(j, Controlword.ENABLE_OPERATION, int(self._targets[j]))

    def estop(self) -> None:
        """Quick stop (controlword 0x02) to every drive at once, by RPDO and SYNC: no SDO round trips."""
        if self.lifecycle.stage in (Stage.DISCONNECTED, Stage.CLOSED):
            return
        self.lifecycle.to(Stage.FAULT)
        self._quick_stopped = True
        for j in range(self.n):
            self.link.send_rpdo(j, Controlword.QUICK_STOP, int(self._targets[j]))
        self.link.sync(self.period_s)  # applied at this SYNC; its TPDOs (within a period) show the quick stop

    def clear_fault(self) -> None:
        """Fault reset (0x80) on faulted drives, disable voltage on quick-stopped ones: all to switch on disabled."""
        self.lifecycle.require("clear_fault", Stage.FAULT, Stage.CONNECTED)
        self.link.bus_error = ""
        self._read_by_sdo()
        for j, sdo in enumerate(self.sdo):
            state = drive_state(int(self.link.statusword[j]))
            if state in (DriveState.FAULT, DriveState.FAULT_REACTION_ACTIVE):
                sdo.write(cia402.CONTROLWORD, 0, "u16", 0, "controlword 0x00")
                sdo.write(cia402.CONTROLWORD, 0, "u16", Controlword.FAULT_RESET, "controlword 0x80 (fault reset)")
            elif state is not DriveState.SWITCH_ON_DISABLED:
                sdo.write(cia402.CONTROLWORD, 0, "u16", Controlword.DISABLE_VOLTAGE, "controlword 0x00")
        self._wait_all(DriveState.SWITCH_ON_DISABLED, "after fault reset (0x80) / disable voltage (0x00)")
        self.link.active_emcy[:] = [None] * self.n
        self._quick_stopped = False
        self.lifecycle.to(Stage.CONNECTED)

    # --- helpers -----------------------------------------------------------------------------------------------
    def _read_by_sdo(self) -> None:
        """A fresh sample without SYNC (connect, enable, fault reset): statusword, position, velocity by SDO."""
        link = self.link
        for j, sdo in enumerate(self.sdo):
            link.statusword[j] = sdo.read(cia402.STATUSWORD, 0, "u16", "statusword")
            link.position[j] = sdo.read(cia402.POSITION_ACTUAL, 0, "i32", "position actual value")
            link.velocity[j] = sdo.read(cia402.VELOCITY_ACTUAL, 0, "i32", "velocity actual value")
        self.seq += 1
        self.stamp_ns = self._now_ns()

    def _command_all(self, word: Controlword, state: DriveState) -> None:
        for sdo in self.sdo:
            sdo.write(cia402.CONTROLWORD, 0, "u16", word, f"controlword 0x{word:02X}")
        self._wait_all(state, f"after controlword 0x{word:02X}")

    def _wait_all(self, wanted: DriveState, after: str) -> None:
        deadline = time.monotonic() + self.config.state_timeout_s
        pending = list(range(self.n))
        while pending:
            pending = [j for j in pending if drive_state(self.sdo[j].read(cia402.STATUSWORD, 0, "u16", "statusword"))
                       is not wanted]
            if not pending:
                break
            if time.monotonic() > deadline:
                words = []
                for j in pending:
                    sw = self.sdo[j].read(cia402.STATUSWORD, 0, "u16", "statusword")
                    words.append(f"{self.config.axis_name(j)} (node {self.config.all_ids[j]}) is "
                                 f"{drive_state(sw).value} "
                                 f"(statusword 0x{sw:04X})")
                emcy = [str(e) for j in pending if (e := self.link.active_emcy[j])]
                raise DriverFault(f"CiA 402 state machine: not {wanted.value} within can.state_timeout_s = "
                                  f"{self.config.state_timeout_s} s {after}: {'; '.join(words)}"
                                  + (f"; last EMCY: {'; '.join(emcy)}" if emcy else ""))
            time.sleep(0.002)
        self._read_by_sdo()

    def _now_ns(self) -> int:
        """When a sample was taken: bus time (SYNCs x period, the virtual nodes' twin time) in simulated pacing,
        monotonic time on the wall clock."""
        if self.config.pace == "simulated":
            return self.link.syncs * round(self.period_s * 1e9)
        return time.monotonic_ns() - self._t0

    def _check_link(self) -> None:
        link, cfg = self.link, self.config
        problem = link.bus_error
        if not problem:
            # Silence counts against the bus's own activity, not the clock: a node is lost when others kept talking
            # for the timeout without it. When nothing at all arrives (this process stalled, or the whole bus is
            # dead), no node is blamed; a dead bus leaves seq stuck and the supervisor's feedback watchdog stops.
            now = link.last_rx
            silent = [j for j in range(self.n) if now - link.heartbeat_at[j] > cfg.heartbeat_timeout_s]
            if silent:
                ages = ", ".join(f"{cfg.axis_name(j)} (node {cfg.all_ids[j]}) "
                                 + (f"silent for {(now - link.heartbeat_at[j]) * 1e3:.0f} ms" if link.heartbeat_at[j]
                                    else "never heard") for j in silent)
                problem = (f"CAN heartbeat lost: {ages} (can.heartbeat_timeout_s = {cfg.heartbeat_timeout_s} s, "
                           f"producer {cfg.heartbeat_ms} ms)")
            elif any(s not in (-1, 0x05) for s in link.nmt_state) and self.lifecycle.stage is not Stage.DISCONNECTED:
                bad = [j for j, s in enumerate(link.nmt_state) if s not in (-1, 0x05)]
                problem = "CAN node left NMT operational: " + ", ".join(
                    f"{cfg.axis_name(j)} (node {cfg.all_ids[j]}) {cia402.NMT_STATES.get(link.nmt_state[j], 'unknown')}"
                    for j in bad)
        if problem:
            if self.lifecycle.stage is Stage.ENABLED:
                self.lifecycle.to(Stage.FAULT)
            raise DriverFault(f"{problem}; check the node, then clear_fault()")

    def _fault_words_for(self, joints: list[int]) -> str:
        words = []
        for j in joints:
            emcy = self.link.active_emcy[j]
            words.append(f"{self.config.axis_name(j)} (node {self.config.all_ids[j]}) in fault"
                         + (f": {emcy.words}" if emcy else " (no EMCY received)"))
        return "; ".join(words)

