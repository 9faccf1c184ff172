"""A virtual joint node reads its PDO layout from its own object dictionary once per change, not per frame: a
remap by SDO (set_data, as the node's SDO server applies a download) must show in the very next frame."""

import struct

from drivers.can import cia402
from sim.can_nodes import JointNode


def _map(node, mapping, comm, entries, kind=1, cob=0x181):
    node.local.set_data(comm, 1, struct.pack("<I", cia402.PDO_DISABLED | cob))
    node.local.set_data(mapping, 0, bytes([0]))
    for k, entry in enumerate(entries, start=1):
        node.local.set_data(mapping, k, struct.pack("<I", cia402.mapping_entry(*entry)))
    node.local.set_data(mapping, 0, bytes([len(entries)]))
    node.local.set_data(comm, 2, bytes([kind]))
    node.local.set_data(comm, 1, struct.pack("<I", cob))


def test_a_remapped_tpdo_and_rpdo_take_effect_at_the_next_frame():
    node = JointNode(1, position_counts=1234)
    node.syncs = 2
    _map(node, cia402.TPDO_MAP, cia402.TPDO_COMM, ((0x6041, 0, 16), (0x6064, 0, 32)))
    assert node.tpdo(0) == (0x181, struct.pack("<Hi", node.statusword, 1234))
    _map(node, cia402.TPDO_MAP, cia402.TPDO_COMM, ((0x6064, 0, 32),), kind=2, cob=0x191)
    assert node.tpdo(0) == (0x191, struct.pack("<i", 1234))
    node.local.set_data(cia402.TPDO_COMM, 1, struct.pack("<I", cia402.PDO_DISABLED | 0x191))
    assert node.tpdo(0) is None  # disabled at once

    _map(node, cia402.RPDO_MAP, cia402.RPDO_COMM, ((0x6040, 0, 16), (0x607A, 0, 32)), cob=0x201)
    node.on_rpdo(struct.pack("<Hi", 0x0F, 99))
    assert node._pending == {cia402.CONTROLWORD: 0x0F, cia402.TARGET_POSITION: 99}
    _map(node, cia402.RPDO_MAP, cia402.RPDO_COMM, ((0x607A, 0, 32),), cob=0x201)
    node._pending.clear()
    node.on_rpdo(struct.pack("<i", -5))
    assert node._pending == {cia402.TARGET_POSITION: -5}


def test_the_interpolation_period_follows_its_object():
    node = JointNode(2)
    node.local.set_data(cia402.INTERPOLATION_PERIOD, 1, bytes([2]))
    node.local.set_data(cia402.INTERPOLATION_PERIOD, 2, struct.pack("<b", -3))
    assert abs(node.interpolation_period_s() - 0.002) < 1e-15
    node.local.set_data(cia402.INTERPOLATION_PERIOD, 1, bytes([4]))
    assert abs(node.interpolation_period_s() - 0.004) < 1e-15
