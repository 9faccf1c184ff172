"""The 1440-byte realtime feedback packet (port 30004, every 8 ms) as a numpy structured dtype, little-endian.

Every field sits at its documented byte offset (fact sheet: dobot-tcp-v4.md, "Realtime feedback packet"); the
reserved gaps are left out of the dtype but keep their bytes. Angles in the packet are degrees, positions mm.
`check` tells a whole, aligned packet from a corrupt or misaligned one; `find_header` finds where the next one starts.
"""

from __future__ import annotations

import numpy as np

PACKET_SIZE = 1440
TEST_VALUE = 0x0123456789ABCDEF
TEST_VALUE_OFFSET = 48
HEADER_SIZE = TEST_VALUE_OFFSET + 8  # MessageSize .. TestValue: enough bytes to recognise a packet start
_SIZE_BYTES = PACKET_SIZE.to_bytes(2, "little")
_TEST_BYTES = TEST_VALUE.to_bytes(8, "little")

# (name, numpy type, count, byte offset), in packet order.
FIELDS: tuple[tuple[str, str, int, int], ...] = (
    ("message_size", "<u2", 1, 0),
    ("digital_inputs", "<u8", 1, 8),
    ("digital_outputs", "<u8", 1, 16),
    ("robot_mode", "<u8", 1, 24),
    ("time_stamp", "<u8", 1, 32),  # ms since 1970
    ("run_time", "<u8", 1, 40),  # ms
    ("test_value", "<u8", 1, 48),
    ("speed_scaling", "<f8", 1, 64),
    ("v_robot", "<f8", 1, 88),
    ("i_robot", "<f8", 1, 96),
    ("program_state", "<f8", 1, 104),
    ("safety_io_in", "<u2", 1, 112),
    ("safety_io_out", "<u2", 1, 114),
    ("q_target", "<f8", 6, 192),  # deg
    ("qd_target", "<f8", 6, 240),
    ("qdd_target", "<f8", 6, 288),
    ("i_target", "<f8", 6, 336),
    ("m_target", "<f8", 6, 384),
    ("q_actual", "<f8", 6, 432),  # deg
    ("qd_actual", "<f8", 6, 480),  # deg/s
    ("i_actual", "<f8", 6, 528),
    ("actual_tcp_force", "<f8", 6, 576),
    ("tool_vector_actual", "<f8", 6, 624),  # x, y, z mm; rx, ry, rz deg
    ("tcp_speed_actual", "<f8", 6, 672),
    ("tcp_force", "<f8", 6, 720),
    ("tool_vector_target", "<f8", 6, 768),
    ("tcp_speed_target", "<f8", 6, 816),
    ("motor_temperatures", "<f8", 6, 864),
    ("joint_modes", "<f8", 6, 912),  # 8 position, 10 torque
    ("v_actual", "<f8", 6, 960),
    ("hand_type", "i1", 4, 1008),
    ("user", "i1", 1, 1012),
    ("tool", "i1", 1, 1013),
    ("run_queued_cmd", "i1", 1, 1014),
    ("pause_cmd_flag", "i1", 1, 1015),
    ("velocity_ratio", "i1", 1, 1016),
    ("acceleration_ratio", "i1", 1, 1017),
    ("xyz_velocity_ratio", "i1", 1, 1019),
    ("r_velocity_ratio", "i1", 1, 1020),
    ("xyz_acceleration_ratio", "i1", 1, 1021),
    ("r_acceleration_ratio", "i1", 1, 1022),
    ("brake_status", "i1", 1, 1025),  # bit5 = J1 ... bit0 = J6
    ("enable_status", "i1", 1, 1026),
    ("drag_status", "i1", 1, 1027),
    ("running_status", "i1", 1, 1028),
    ("error_status", "i1", 1, 1029),
    ("jog_status_cr", "i1", 1, 1030),
    ("cr_robot_type", "i1", 1, 1031),  # 101 Nova2, 103 Nova5
    ("drag_button_signal", "i1", 1, 1032),
    ("enable_button_signal", "i1", 1, 1033),
    ("record_button_signal", "i1", 1, 1034),
    ("reappear_button_signal", "i1", 1, 1035),
    ("jaw_button_signal", "i1", 1, 1036),
    ("six_force_online", "i1", 1, 1037),
    ("collision_state", "i1", 1, 1038),
    ("arm_approach_state", "i1", 1, 1039),
    ("j4_approach_state", "i1", 1, 1040),
    ("j5_approach_state", "i1", 1, 1041),
    ("j6_approach_state", "i1", 1, 1042),
    ("vibration_dis_z", "<f8", 1, 1104),
    ("current_command_id", "<u8", 1, 1112),
    ("m_actual", "<f8", 6, 1120),
    ("load", "<f8", 1, 1168),
    ("center_x", "<f8", 1, 1176),
    ("center_y", "<f8", 1, 1184),
    ("center_z", "<f8", 1, 1192),
    ("user_value", "<f8", 6, 1200),
    ("tool_value", "<f8", 6, 1248),
    ("six_force_value", "<f8", 6, 1304),
    ("target_quaternion", "<f8", 4, 1352),  # qw, qx, qy, qz
    ("actual_quaternion", "<f8", 4, 1384),
    ("auto_manual_mode", "<u2", 1, 1416),  # 0 off, 1 manual, 2 auto
    ("export_status", "<u2", 1, 1418),
    ("safety_state", "i1", 1, 1420),  # bits active-low, see drivers.dobot.modes.SafetyBit
)

FEEDBACK_DTYPE = np.dtype({
    "names": [f[0] for f in FIELDS],
    "formats": [f[1] if f[2] == 1 else (f[1], (f[2],)) for f in FIELDS],
    "offsets": [f[3] for f in FIELDS],
    "itemsize": PACKET_SIZE,
})


def new_packet() -> np.ndarray:
    """A zeroed packet (shape ()) with MessageSize and TestValue set and every safety condition clear."""
    packet = np.zeros((), dtype=FEEDBACK_DTYPE)
    packet["message_size"] = PACKET_SIZE
    packet["test_value"] = TEST_VALUE
    packet["safety_state"] = -1  # 0xFF: active-low, nothing present
    return packet


def view(buffer) -> np.ndarray:
    """The packet in `buffer` (exactly 1440 bytes) as a structured scalar array, without copying."""
    return np.frombuffer(buffer, dtype=FEEDBACK_DTYPE, count=1)[0]


def check(buffer) -> str | None:
    """None for a whole, aligned packet; otherwise why not ("bad MessageSize ...", "bad TestValue ...")."""
    size = int.from_bytes(buffer[0:2], "little")
    if size != PACKET_SIZE:
        return f"bad MessageSize {size} (expected {PACKET_SIZE})"
    test = int.from_bytes(buffer[TEST_VALUE_OFFSET:HEADER_SIZE], "little")
    if test != TEST_VALUE:
        return f"bad TestValue {test:#018x} (expected {TEST_VALUE:#018x})"
    return None


def find_test_value(buffer: bytes | bytearray, start: int, end: int) -> int | None:
    """First packet start p >= start whose TestValue (at p + 48) lies in buffer[:end], whatever its MessageSize.

    Inside a whole packet no TestValue can appear except at offset 48: one elsewhere means this packet was cut short
    and another (possibly damaged) one began.
    """
    found = buffer.find(_TEST_BYTES, start + TEST_VALUE_OFFSET, end)
    return None if found < 0 else found - TEST_VALUE_OFFSET


def find_header(buffer: bytes | bytearray, start: int, end: int) -> int | None:
    """First offset p in [start, end - HEADER_SIZE] where a packet header (MessageSize + TestValue) begins."""
    position = start + TEST_VALUE_OFFSET
    while True:
        found = buffer.find(_TEST_BYTES, position, end)
        if found < 0:
            return None
        p = found - TEST_VALUE_OFFSET
        if buffer[p : p + 2] == _SIZE_BYTES:
            return p
        position = found + 1
