"""One virtual CiA 402 joint module: a canopen LocalNode (the shipped EDS) with the drive's state machine and CSP.

SDO reads of the live objects (statusword, positions, mode display) come from the drive; SDO writes of the
controlword and mode act on it at once, PDO writes at the next SYNC (synchronous RPDO). PDO layouts are read from
the node's own mapping objects, so whatever the master configured by SDO is what goes on the bus; they are read once
after each change of the dictionary (`_Dictionary`), not per frame (the per-SYNC reads were most of a node's cost).
Fault hooks (refuse an SDO, go to fault, drop frames, fall silent) are plain attributes the rig sets.
"""

from __future__ import annotations

import struct
from pathlib import Path

import canopen
from canopen.sdo.exceptions import SdoAbortedError

from drivers.can import cia402
from drivers.can.cia402 import DriveState

EDS = Path(__file__).with_name("cia402_joint.eds")
_KINDS = {(0x6040, 16): "<H", (0x6041, 16): "<H", (0x607A, 32): "<i", (0x6064, 32): "<i", (0x606C, 32): "<i",
          (0x6060, 8): "<b", (0x6061, 8): "<b", (0x603F, 16): "<H", (0x1001, 8): "<B"}


class _Dictionary(canopen.LocalNode):
    """A LocalNode that counts the changes of its stored data (SDO downloads, any set_data), after they are stored."""

    def __init__(self, node_id: int, eds: str):
        super().__init__(node_id, eds)
        self.changes = 0

    def set_data(self, index: int, subindex: int, data: bytes, check_writable: bool = False) -> None:
        super().set_data(index, subindex, data, check_writable)
        self.changes += 1


class _Layout:
    """The PDO configuration, interpolation period and heartbeat time as the dictionary holds them at one change."""

    def __init__(self, node: "JointNode"):
        self.changes = node.local.changes  # read before the objects: a change meanwhile makes the next use reread
        self.rpdo = [(index, _KINDS.get((index, bits)), bits // 8) for index, _, bits in node._mapping(cia402.RPDO_MAP)]
        self.rpdo_cob = node._u32(cia402.RPDO_COMM, 1)
        self.tpdo = []
        for which in (0, 1):
            entries = [(index, _KINDS[(index, bits)]) for index, _, bits in node._mapping(cia402.TPDO_MAP + which)
                       if (index, bits) in _KINDS]
            self.tpdo.append((node._u32(cia402.TPDO_COMM + which, 1),
                              node.local.get_data(cia402.TPDO_COMM + which, 2)[0],
                              tuple(index for index, _ in entries),
                              struct.Struct("<" + "".join(fmt[1:] for _, fmt in entries))))
        value = node.local.get_data(cia402.INTERPOLATION_PERIOD, 1)[0]
        index = struct.unpack("<b", node.local.get_data(cia402.INTERPOLATION_PERIOD, 2))[0]
        self.period_s = value * 10.0 ** index
        self.heartbeat_s = int.from_bytes(node.local.get_data(cia402.HEARTBEAT_PRODUCER, 0), "little") / 1000


class JointNode:
    def __init__(self, node_id: int, position_counts: int = 0):
        self.id = node_id
        self.local = _Dictionary(node_id, str(EDS))
        self._layout: _Layout | None = None
        self.state = DriveState.SWITCH_ON_DISABLED
        self.controlword = 0
        self.mode = 0
        self.position = position_counts  # counts, sampled at each SYNC
        self.velocity = 0
        self.target = position_counts  # latched at SYNC
        self.error_code = 0
        self._pending: dict[int, int] = {}  # RPDO values waiting for the next SYNC
        self.refuse: dict[int, int] = {}  # hook: index -> abort code for SDO writes to it
        self.drop_tpdos = 0  # hook: this many TPDO frames are not sent (-1: all)
        self.silent = False  # hook: sends nothing at all (a dead node)
        self.syncs = 0  # SYNCs seen while operational (synchronous TPDOs of type n answer every n-th)
        self.heartbeat_sent = 0.0  # monotonic time of the last heartbeat sent with a SYNC's answer (rig)
        self.local.add_read_callback(self._on_read)
        self.local.add_write_callback(self._on_write)

    # --- the drive ---------------------------------------------------------------------------------------------
    @property
    def statusword(self) -> int:
        word = cia402.STATUSWORD_OF[self.state] | cia402.REMOTE_BIT
        return word | (cia402.TARGET_REACHED_BIT if self.target == self.position else 0)

    @property
    def enabled(self) -> bool:
        return self.state is DriveState.OPERATION_ENABLED and self.mode == cia402.CSP

    def apply_controlword(self, word: int) -> None:
        previous, self.controlword = self.controlword, word
        new = cia402.next_state(self.state, word, previous)
        if new is DriveState.OPERATION_ENABLED and self.state is not DriveState.OPERATION_ENABLED:
            self.target = self.position  # enabling never jumps, whatever target was written before
        if self.state is DriveState.FAULT and new is not DriveState.FAULT:
            self.error_code = 0
            self.local.emcy.reset()
        self.state = new

    def go_to_fault(self, code: int) -> None:
        self.state, self.error_code = DriveState.FAULT, code

    def on_sync(self) -> None:
        """Apply the RPDO values received since the last SYNC (synchronous RPDO)."""
        self.syncs += 1
        pending, self._pending = self._pending, {}
        if cia402.CONTROLWORD in pending:
            self.apply_controlword(pending[cia402.CONTROLWORD])
        if cia402.TARGET_POSITION in pending and self.enabled:
            self.target = pending[cia402.TARGET_POSITION]

    # --- PDOs --------------------------------------------------------------------------------------------------
    def layout(self) -> _Layout:
        """The configuration as the dictionary holds it now (reread after any change of it)."""
        layout = self._layout
        if layout is None or layout.changes != self.local.changes:
            layout = self._layout = _Layout(self)
        return layout

    def on_rpdo(self, data: bytes) -> None:
        offset = 0
        for index, fmt, size in self.layout().rpdo:
            if fmt is None or offset + size > len(data):
                return
            self._pending[index] = struct.unpack_from(fmt, data, offset)[0]
            offset += size

    def tpdo(self, which: int) -> tuple[int, bytes] | None:
        """(COB-ID, data) of TPDO `which` (0 or 1) as mapped now, or None when disabled or dropped."""
        cob, kind, indices, packer = self.layout().tpdo[which]
        if cob & cia402.PDO_DISABLED or self.silent or not 1 <= kind <= 240 or self.syncs % kind:
            return None
        if self.drop_tpdos:
            self.drop_tpdos -= 1 if self.drop_tpdos > 0 else 0
            return None
        values = {0x6041: self.statusword, 0x6064: self.position, 0x606C: self.velocity, 0x6061: self.mode,
                  0x603F: self.error_code}
        return cob & 0x7FF, packer.pack(*[values[index] for index in indices])

    def rpdo_cob(self) -> int:
        return self.layout().rpdo_cob & 0x7FF

    def interpolation_period_s(self) -> float:
        return self.layout().period_s

    def heartbeat_s(self) -> float:
        """The producer time (0x1017) in s; 0: no heartbeat."""
        return self.layout().heartbeat_s

    def _mapping(self, index: int) -> list[tuple[int, int, int]]:
        count = self.local.get_data(index, 0)[0]
        return [cia402.split_mapping(self._u32(index, k)) for k in range(1, count + 1)]

    def _u32(self, index: int, sub: int) -> int:
        return struct.unpack("<I", self.local.get_data(index, sub))[0]

    # --- SDO callbacks -----------------------------------------------------------------------------------------
    def _on_read(self, index: int, subindex: int, od) -> int | None:
        live = {0x6041: self.statusword, 0x6064: self.position, 0x606C: self.velocity, 0x6061: self.mode,
                0x6060: self.mode, 0x603F: self.error_code, 0x6040: self.controlword, 0x607A: self.target}
        return live.get(index)

    def _on_write(self, index: int, subindex: int, od, data: bytes) -> None:
        if index in self.refuse:
            raise SdoAbortedError(self.refuse[index])
        if index == cia402.MODES_OF_OPERATION:
            mode = struct.unpack("<b", data)[0]
            if mode != cia402.CSP:
                raise SdoAbortedError(0x06090030)  # this drive offers CSP only (0x6502 bit 7)
            self.mode = mode
        elif index == cia402.CONTROLWORD:
            self.apply_controlword(struct.unpack("<H", data)[0])
        elif index == cia402.TARGET_POSITION:
            self.target = struct.unpack("<i", data)[0]
        elif index in (cia402.RPDO_MAP, cia402.TPDO_MAP, cia402.TPDO_MAP + 1) and subindex > 0:
            entry = struct.unpack("<I", data)[0]
            if entry and (entry >> 16, entry & 0xFF) not in _KINDS:
                raise SdoAbortedError(0x06040041)  # object cannot be mapped to the PDO
