import can
from drivers.can.config import CanConfig
from drivers.can.link import CanLink


def test_the_bus_log_keeps_the_frames_that_arrived_just_before_close(tmp_path):
    log = tmp_path / "bus.log"
    link = CanLink(CanConfig(channel="test-can-log-close", log=str(log)))
    link.open()
    with can.Bus(interface="virtual", channel="test-can-log-close") as node:  # another node on the bus
        for _ in range(3000):
            node.send(can.Message(arbitration_id=0x701, data=[5], is_extended_id=False))
    link.close()  # at once: the log's reader thread is still behind
    link.close()  # and closing twice is harmless
    assert log.read_text().count(" 701#05") == 3000
