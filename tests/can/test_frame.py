"""drivers.can.frame: the hot path's frames copy as python-can's own deep copy would (what every receiver of the
virtual bus gets), only cheaper."""

from copy import deepcopy

import can

from drivers.can.frame import Frame


def test_a_frame_copies_like_a_message_and_owns_its_data():
    for channel in (None, "vcan-7", 3):
        frame = Frame(arbitration_id=0x181, is_extended_id=False, data=b"\x37\x02\x10\x00\x00\x00", channel=channel,
                      timestamp=12.5)
        copy = deepcopy(frame)
        assert copy.equals(deepcopy(can.Message(arbitration_id=0x181, is_extended_id=False, channel=channel,
                                                data=b"\x37\x02\x10\x00\x00\x00", timestamp=12.5)))
        assert type(copy) is can.Message and copy.channel == channel and copy.dlc == 6
        copy.data[0] = 0
        assert frame.data[0] == 0x37
