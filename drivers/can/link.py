"""The master's side of the bus: the canopen network, SYNC, the per-node PDOs, heartbeats, EMCY and error frames.

Receive callbacks run on the notifier thread and only store numbers; the servo thread publishes a complete set of
TPDOs per SYNC (`sync`). Hot-path frames are packed with struct (one RPDO per node per tick) rather than through
canopen's PDO objects: the mapping is fixed by the driver at connect, so the layout is known; they go out as
drivers.can.frame Frames (no generic deep copy per receiver on the virtual bus).
"""

from __future__ import annotations

import struct
import threading
import time

import can
import canopen
import numpy as np

from drivers.can import cia402, frame
from drivers.can.bus_log import CandumpLog
from drivers.can.config import CanConfig
from stack.core.errors import DriverFault

PDO = struct.Struct("<Hi")  # the first entry is controlword / statusword (CiA 402), then a 32-bit value
BUS_OFF = 0x40  # CAN_ERR_BUSOFF: the error class (id) of a bus-off error frame, as SocketCAN reports it


class Emergency:
    __slots__ = ("axis", "node_id", "code", "register", "words", "time")

    def __init__(self, axis: str, node_id: int, code: int, register: int, words: str, stamp: float):
        self.axis, self.node_id, self.code, self.register, self.words, self.time = \
            axis, node_id, code, register, words, stamp

    def __str__(self) -> str:
        return f"{self.axis} (node {self.node_id}): {self.words}"


class CanLink:
    """One bus handle for the master (and one for the candump log, when asked)."""

    def __init__(self, config: CanConfig):
        self.config = config
        self.ids = config.all_ids
        n = len(self.ids)
        self.network = canopen.Network()
        self.nodes: list[canopen.RemoteNode] = []
        self._incoming_sw, self._incoming_pos, self._incoming_vel = np.zeros(n, int), np.zeros(n), np.zeros(n)
        self.statusword, self.position, self.velocity = np.zeros(n, int), np.zeros(n), np.zeros(n)
        self._full = (1 << (2 * n)) - 1  # bit 2j: joint j's TPDO1, bit 2j + 1: its TPDO2
        self._positions_only = sum(1 << (2 * j) for j in range(n))
        self._want = self._full
        self._got = 0
        self._complete = threading.Event()
        self._lock = threading.Lock()
        self.heartbeat_at = [0.0] * n  # time.monotonic() of each node's last heartbeat (0: none yet)
        self.last_rx = 0.0  # time.monotonic() of the newest frame from any node (the bus showing life)
        self.nmt_state = [-1] * n
        self.booted: set[int] = set()  # node ids heard on 0x700 + id (boot-up or heartbeat), configured or not
        self.emergencies: list[Emergency] = []
        self.active_emcy: list[Emergency | None] = [None] * n
        self.bus_error = ""  # the first bus-level failure (bus-off, error frame, send failure)
        self.syncs = 0
        self.log: CandumpLog | None = None
        self._log_bus = self._log_notifier = None

    # --- open / close -----------------------------------------------------------------------------------------
    def open(self) -> None:
        cfg = self.config
        self.network.listeners.append(_Watcher(self))
        try:
            self.network.connect(interface=cfg.interface, channel=cfg.channel, receive_own_messages=False)
            if cfg.log:
                self.log = CandumpLog(cfg.log, cfg.channel)
                self._log_bus = can.Bus(interface=cfg.interface, channel=cfg.channel)
                self._log_notifier = can.Notifier(self._log_bus, [self.log], 0.5)
        except (can.CanError, OSError, ValueError) as err:
            raise DriverFault(f"cannot open CAN {cfg.interface} channel {cfg.channel!r}: {err}; check can.interface "
                              "and can.channel (socketcan needs the device up: ip link set can0 up type can bitrate "
                              "1000000)") from None
        for joint, node_id in enumerate(self.ids):
            node = canopen.RemoteNode(node_id, canopen.ObjectDictionary())
            self.network.add_node(node)
            node.emcy.add_callback(lambda e, j=joint: self._on_emcy(j, e))
            self.network.subscribe(cia402.TPDO1_BASE + node_id, lambda c, d, t, j=joint: self._on_tpdo(j, 0, d))
            self.network.subscribe(cia402.TPDO2_BASE + node_id, lambda c, d, t, j=joint: self._on_tpdo(j, 1, d))
            node.nmt.add_heartbeat_callback(lambda state, j=joint: self._on_heartbeat(j, state))
            self.nodes.append(node)

    def close(self) -> None:
        try:
            self.network.disconnect()
        except (can.CanError, OSError, RuntimeError):
            pass
        if self._log_notifier is not None:
            self._log_notifier.stop(0.5)
            for _ in range(100_000):  # the frames sent just before close, still queued when the notifier stopped
                msg = self._log_bus.recv(0)
                if msg is None:
                    break
                self.log.on_message_received(msg)
            self._log_bus.shutdown()
            self._log_bus = self._log_notifier = None  # closing twice (a with block, then teardown) is fine
        if self.log is not None:
            self.log.close()

    # --- hot path ---------------------------------------------------------------------------------------------
    def send_rpdo(self, joint: int, controlword: int, counts: int) -> None:
        self._send(cia402.RPDO1_BASE + self.ids[joint], PDO.pack(controlword, counts))

    def sync(self, timeout_s: float) -> bool:
        """SYNC, then wait for every node's two TPDOs; True when a complete, fresh set was published."""
        self._complete.clear()
        self.syncs += 1
        with self._lock:  # TPDO2 (velocity) answers every velocity_every-th SYNC (its transmission type)
            self._got = 0
            self._want = self._full if self.syncs % self.config.velocity_every == 0 else self._positions_only
        self._send(cia402.SYNC_ID, b"")
        if not self._complete.wait(timeout_s):
            return False
        with self._lock:
            self.statusword[:] = self._incoming_sw
            self.position[:] = self._incoming_pos
            self.velocity[:] = self._incoming_vel
        return True

    def _send(self, can_id: int, data: bytes) -> None:
        try:
            frame.send(self.network, can_id, data)
        except (can.CanError, RuntimeError) as err:
            self.bus_error = self.bus_error or f"CAN send of 0x{can_id:03X} failed ({err}): bus-off or link down"
            raise DriverFault(f"{self.bus_error}; check the cabling and termination, then clear_fault()") from None

    # --- receive callbacks (notifier thread) ------------------------------------------------------------------
    def _on_tpdo(self, joint: int, which: int, data: bytes) -> None:
        if len(data) < PDO.size:
            return
        sw, value = PDO.unpack_from(data)
        with self._lock:
            self._incoming_sw[joint] = sw
            if which == 0:
                self._incoming_pos[joint] = value
            else:
                self._incoming_vel[joint] = value
            self._got |= 1 << (2 * joint + which)
            if self._got & self._want == self._want:
                self._complete.set()

    def _on_heartbeat(self, joint: int, state: int) -> None:
        self.heartbeat_at[joint] = time.monotonic()
        self.nmt_state[joint] = state

    def _on_emcy(self, joint: int, error) -> None:
        words = cia402.describe_emcy(error.code, error.register, bytes(error.data))
        entry = Emergency(self.config.axis_name(joint), self.ids[joint], error.code, error.register, words,
                          time.monotonic())
        self.emergencies.append(entry)
        self.active_emcy[joint] = None if error.code & 0xFF00 == 0 else entry

    def on_frame(self, msg: can.Message) -> None:
        self.last_rx = time.monotonic()
        if msg.is_error_frame:
            kind = "bus-off" if msg.arbitration_id & BUS_OFF else f"error frame (class 0x{msg.arbitration_id:X})"
            self.bus_error = self.bus_error or f"CAN {kind} on {self.config.channel}"
        elif msg.arbitration_id & 0x780 == cia402.HEARTBEAT_BASE and msg.arbitration_id != cia402.HEARTBEAT_BASE:
            self.booted.add(msg.arbitration_id & 0x7F)


class _Watcher(can.Listener):
    """Sees every frame before canopen does (canopen drops error frames): boot-ups of any id, bus errors."""

    def __init__(self, link: CanLink):
        self.link = link

    def on_message_received(self, msg: can.Message) -> None:
        self.link.on_frame(msg)
