"""Sending a raw frame on a canopen network cheaply: the hot path's SYNC, RPDOs and (on the virtual nodes) TPDOs.

python-can's virtual bus deep-copies every frame once per receiver (copy.deepcopy of the message, its channel and
its data: ~25 us a frame on a 2 vCPU VM, most of the per-frame cost at 21 frames a tick). A `Frame` is a can.Message
whose copy is built directly: a plain can.Message with the same fields and its own bytearray, which is all the
deep copy produces for a frame whose channel is None, a str or an int. `send` is canopen's Network.send_message
with that frame (the same lock, the same checks, the same errors); socketcan's send is one write either way.
"""

from __future__ import annotations

from copy import deepcopy

import can

_PLAIN = (str, int, type(None))


class Frame(can.Message):
    __slots__ = ()

    def __deepcopy__(self, memo) -> can.Message:
        channel = self.channel if isinstance(self.channel, _PLAIN) else deepcopy(self.channel, memo)
        return can.Message(timestamp=self.timestamp, arbitration_id=self.arbitration_id,
                           is_extended_id=self.is_extended_id, is_remote_frame=self.is_remote_frame,
                           is_error_frame=self.is_error_frame, channel=channel, dlc=self.dlc,
                           data=bytearray(self.data), is_fd=self.is_fd, is_rx=self.is_rx,
                           bitrate_switch=self.bitrate_switch, error_state_indicator=self.error_state_indicator)


def send(network, can_id: int, data: bytes) -> None:
    """network.send_message(can_id, data) without its deep-copy cost on the virtual bus."""
    if not network.bus:
        raise RuntimeError("Not connected to CAN bus")
    msg = Frame(is_extended_id=can_id > 0x7FF, arbitration_id=can_id, data=data)
    with network.send_lock:
        network.bus.send(msg)
    network.check()
