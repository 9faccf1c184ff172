"""Six virtual CiA 402 joint modules (and the gripper's) on one bus, driven by the MuJoCo twin: the arm a CanDriver
talks to.

On each SYNC the rig applies the RPDOs, hands the enabled joints' targets to the twin's servo (over the nodes'
interpolation period, as a CSP drive interpolates), steps the physics one period, and answers with every node's
TPDOs sampled from the twin. Joints whose drive is not enabled hold their reference. Fault hooks: `silence` (a node
stops its heartbeat and everything else), `emcy` (an EMCY, optionally with the drive going to fault), `refuse_sdo`,
`drop_frames`, `bus_off` (an error frame on the bus); `absent` node ids never boot.
"""

from __future__ import annotations

import threading
import time

import can
import canopen
import numpy as np

from drivers.can import cia402
from drivers.can.cia402 import DriveState
from drivers.can import frame
from drivers.can.config import CanConfig, JointScale
from sim.can_nodes.joint_node import JointNode
from sim.twin import Twin


class VirtualJointRig:
    def __init__(self, twin: Twin, config: CanConfig = CanConfig(), node_ids: tuple[int, ...] | None = None,
                 absent: tuple[int, ...] = ()):
        """`node_ids`: the ids the modules really have (default: the config's); `absent`: ids that never boot."""
        self.twin, self.config = twin, config
        self.ids = tuple(node_ids or config.node_ids)
        self.scales: tuple[JointScale, ...] = config.joints
        self.absent = set(absent)
        q = twin.joint_positions()
        self.nodes = [JointNode(n, s.to_counts(q[j])) for j, (n, s) in enumerate(zip(self.ids, self.scales))]
        self.gripper_node = None  # the gripper's module: position = opening x gripper_counts
        if config.gripper_node:
            self.gripper_node = JointNode(config.gripper_node, round(twin.gripper_opening() * config.gripper_counts))
            self.nodes.append(self.gripper_node)
        self.network = canopen.Network()
        self.syncs = 0
        self.step_s = 0.0  # wall time spent in physics, for the benchmark
        self._lock = threading.Lock()
        self._hold = q.copy()
        self.gripper = twin.gripper_opening()  # the gripper's commanded opening (held while its drive is off)

    def start(self) -> "VirtualJointRig":
        self.network.connect(interface=self.config.interface, channel=self.config.channel, receive_own_messages=False)
        for node in self.nodes:
            if node.id in self.absent:
                continue
            self.network.add_node(node.local)
            node.local.nmt.send_command(0x82)  # power on: boot-up, then pre-operational and its heartbeat
            node.local.nmt.send_command(0x80)
            self.network.subscribe(cia402.RPDO1_BASE + node.id, lambda c, d, t, n=node: self._on_rpdo(n, d))
        self.network.subscribe(cia402.NMT_ID, self._on_nmt)
        self.network.subscribe(cia402.SYNC_ID, self._on_sync)
        return self

    def close(self) -> None:
        for node in self.nodes:
            node.local.nmt.stop_heartbeat()
        self.network.disconnect()

    def __enter__(self) -> "VirtualJointRig":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    # --- fault hooks -------------------------------------------------------------------------------------------
    def node(self, node_id: int) -> JointNode:
        return next(n for n in self.nodes if n.id == node_id)

    def silence(self, node_id: int) -> None:
        """The node dies: no heartbeat, no PDOs, no SDO answers."""
        node = self.node(node_id)
        node.silent = True
        node.local.nmt.stop_heartbeat()
        node.local.remove_network()

    def emcy(self, node_id: int, code: int = 0x2310, register: int = 0x03, fault: bool = True) -> None:
        node = self.node(node_id)
        with self._lock:
            if fault:
                node.go_to_fault(code)
            node.local.emcy.send(code, register, b"")

    def refuse_sdo(self, node_id: int, index: int, abort_code: int = 0x08000022) -> None:
        self.node(node_id).refuse[index] = abort_code

    def drop_frames(self, node_id: int, count: int = -1) -> None:
        """Drop the node's next `count` TPDO frames (-1: all of them from now on; 0: stop dropping)."""
        self.node(node_id).drop_tpdos = count

    def bus_off(self) -> None:
        self.network.bus.send(can.Message(arbitration_id=0x40, is_error_frame=True, is_extended_id=True,
                                          data=bytes(8)))

    # --- bus callbacks (the rig's notifier thread) -------------------------------------------------------------
    def _on_nmt(self, can_id: int, data: bytes, timestamp: float) -> None:
        command, target = data[0], data[1]
        for node in self.nodes:
            if node.silent or node.id in self.absent or target not in (0, node.id):
                continue
            if command in (0x81, 0x82):  # reset: the node boots again (LocalNode answers no boot-up by itself)
                node.local.nmt.send_command(0x82)
                node.local.nmt.send_command(0x80)

    def _heartbeat_due(self, node: JointNode, now: float) -> list[tuple[int, bytes]]:
        """A heartbeat with this SYNC's answer when one is due: a drive's firmware keeps its heartbeat on time while
        it serves the bus, and in one Python process the producer threads alone can be starved for longer than the
        consumer's timeout (seen here under load). The periodic producer (canopen's) keeps running beside it."""
        period = node.heartbeat_s()
        if not period or now - node.heartbeat_sent < period:
            return []
        node.heartbeat_sent = now
        return [(cia402.HEARTBEAT_BASE + node.id, bytes([0x05]))]

    def _on_rpdo(self, node: JointNode, data: bytes) -> None:
        if node.local.nmt.state == "OPERATIONAL" and not node.silent:
            with self._lock:
                node.on_rpdo(data)

    def _on_sync(self, can_id: int, data: bytes, timestamp: float) -> None:
        """One physics step for all nodes, then every node's TPDOs in one pass (sent after the lock is released)."""
        live = [n for n in self.nodes if not n.silent and n.id not in self.absent]
        with self._lock:
            operational = {n.id for n in live if n.local.nmt.state == "OPERATIONAL"}
            for node in live:
                if node.id in operational:
                    node.on_sync()
            period = live[0].interpolation_period_s() if live else 0.0
            servo = self.twin.servo.reference
            for j, node in enumerate(self.nodes[:6]):
                self._hold[j] = self.scales[j].to_rad(node.target) if node.enabled and not node.silent else servo[j]
            grip = self.gripper_node
            if grip is not None and grip.enabled and not grip.silent:
                self.gripper = min(max(grip.target / self.config.gripper_counts, 0.0), 1.0)
            self.twin.command(self._hold, self.gripper, period)
            self.twin.step_to(self.twin.time + period)
            self.syncs += 1
            q, dq = self.twin.joint_positions().tolist(), self.twin.joint_velocities().tolist()
            frames = []
            opening = self.twin.gripper_opening()
            now = time.monotonic()
            for j, node in enumerate(self.nodes):
                if node is self.gripper_node:
                    counts = round(opening * self.config.gripper_counts)
                    node.velocity, node.position = round((counts - node.position) / period) if period else 0, counts
                else:
                    scale = self.scales[j]
                    node.position = scale.to_counts(q[j])
                    node.velocity = round(dq[j] * scale.counts_per_rad)
                if node.state is DriveState.QUICK_STOP_ACTIVE:
                    node.target = node.position
                if node.id in operational:  # live and operational
                    frames += self._heartbeat_due(node, now)
                    frames += [f for f in (node.tpdo(0), node.tpdo(1)) if f is not None]
        for cob, payload in frames:
            frame.send(self.network, cob, payload)
