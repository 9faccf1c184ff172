"""Every frame on the bus in candump's log format (`candump -L`): `(timestamp) channel ID#DATA`, one a line.

A listener on its own bus handle sees what the master and the nodes send alike, as candump does; the file replays
with can-utils' canplayer and reads with python-can's CanutilsLogReader. Error frames are written with the CAN_ERR
flag (0x20000000) and the error class as their id, as candump writes them.
"""

from __future__ import annotations

from pathlib import Path

import can

CAN_ERR_FLAG = 0x2000_0000


def format_frame(msg: can.Message, channel: str) -> str:
    if msg.is_error_frame:
        ident = f"{CAN_ERR_FLAG | (msg.arbitration_id & 0x1FFF_FFFF):08X}"
    elif msg.is_extended_id:
        ident = f"{msg.arbitration_id:08X}"
    else:
        ident = f"{msg.arbitration_id:03X}"
    data = "R" if msg.is_remote_frame else msg.data.hex().upper()
    return f"({msg.timestamp:.6f}) {channel} {ident}#{data}\n"


class CandumpLog(can.Listener):
    """Writes frames as they arrive (line-buffered: a crash loses at most the line being written)."""

    def __init__(self, path: str | Path, channel: str):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.channel = channel.replace(" ", "_")
        self.file = open(self.path, "w", buffering=1)
        self.frames = 0

    def on_message_received(self, msg: can.Message) -> None:
        if self.file.closed:
            return
        self.file.write(format_frame(msg, self.channel))
        self.frames += 1

    def stop(self) -> None:
        """The notifier's call when it stops: the file stays open for the frames still queued (`close` ends it)."""
        if not self.file.closed:
            self.file.flush()

    def close(self) -> None:
        if not self.file.closed:
            self.file.close()
