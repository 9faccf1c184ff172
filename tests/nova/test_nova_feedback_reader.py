"""The feedback reader over real sockets: exact 1440-byte framing whatever the TCP chunking, corrupt and short
packets rejected and counted, alignment recovered, reconnection after a drop."""

import time

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drivers.dobot import feedback
from drivers.dobot.feedback_reader import FeedbackReader

LOOPBACK = "127.0.0.1"


def packet(command_id: int) -> bytes:
    p = feedback.new_packet()
    p["current_command_id"] = command_id
    p["q_actual"] = [command_id, 1, 2, 3, 4, 5]
    return p.tobytes()


def read_all(port: int, expected: int, timeout_s: float = 5.0):
    ids = []
    reader = FeedbackReader(LOOPBACK, port, read_timeout_s=0.2,
                            on_packet=lambda view, seq, stamp: ids.append(int(view["current_command_id"])))
    reader.start()
    deadline = time.monotonic() + timeout_s
    while reader.stats().packets + reader.stats().corrupt + reader.stats().truncated < expected \
            and time.monotonic() < deadline:
        time.sleep(0.005)
    time.sleep(0.02)
    reader.close()
    return ids, reader.stats()


# byte_server is a factory (a fresh server per call), so sharing it across examples is safe.
@settings(max_examples=25, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(count=st.integers(1, 6), data=st.data())
def test_any_fragmentation_or_coalescing_yields_exactly_the_packets_sent(byte_server, count, data):
    stream = b"".join(packet(i) for i in range(count))
    cuts = sorted(data.draw(st.sets(st.integers(1, len(stream) - 1), max_size=20)))
    chunks = [stream[a:b] for a, b in zip([0, *cuts], [*cuts, len(stream)])]
    server = byte_server(chunks)
    ids, stats = read_all(server.port, count)
    assert ids == list(range(count))
    assert (stats.packets, stats.corrupt, stats.truncated, stats.bytes_skipped) == (count, 0, 0, 0)


def test_one_byte_at_a_time_still_frames(byte_server):
    stream = packet(7) + packet(8)
    server = byte_server([stream[i : i + 1] for i in range(len(stream))])
    ids, stats = read_all(server.port, 2)
    assert ids == [7, 8] and stats.corrupt == 0


def test_corrupt_and_short_packets_are_rejected_counted_and_alignment_recovers(byte_server):
    bad_test = bytearray(packet(1))
    bad_test[feedback.TEST_VALUE_OFFSET + 3] ^= 0x55
    bad_size = bytearray(packet(5))
    bad_size[0:2] = (1000).to_bytes(2, "little")
    stream = [packet(0), bytes(bad_test), packet(2), packet(3)[:700], packet(4), bytes(bad_size), packet(6),
              b"\x00\x01garbage-between-packets-of-37-bytes!", packet(7), packet(8)]
    server = byte_server([b"".join(stream)])
    ids, stats = read_all(server.port, 9)
    assert ids == [0, 2, 4, 6, 7, 8]
    assert stats.corrupt == 3  # bad TestValue, bad MessageSize, garbage in front of a packet
    assert stats.truncated == 1  # packet 3, cut short and followed by packet 4
    assert stats.resyncs == 1  # after the bad MessageSize the reader had to search for the next header
    assert stats.packets == 6


def test_a_stream_ending_mid_packet_counts_a_truncated_packet(byte_server):
    server = byte_server([packet(0) + packet(1)[:500]])
    ids, stats = read_all(server.port, 2)
    assert ids == [0] and stats.truncated == 1


def test_readers_see_fresh_sequence_numbers_and_reconnect_after_a_drop(controller):
    reader = FeedbackReader(LOOPBACK, controller.feedback_port)
    other = FeedbackReader(LOOPBACK, controller.feedback_port)  # the controller takes several feedback clients
    reader.start()
    other.start()
    try:
        seq, _ = reader.wait_newer(0, 1.0)
        seq2, _ = reader.wait_newer(seq, 1.0)
        assert seq2 > seq >= 1
        assert other.wait_newer(0, 1.0)[0] >= 1
        controller.hooks.drop_feedback()
        deadline = time.monotonic() + 3.0
        while reader.stats().reconnects == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        before = reader.latest_seq()[0]
        assert reader.wait_newer(before, 1.0)[0] > before  # packets flow again after reconnecting
        assert reader.stats().reconnects >= 1
        assert reader.stats().corrupt == 0
    finally:
        reader.close()
        other.close()
    assert not reader.running


def test_emulator_corruption_hooks_are_caught_end_to_end(controller):
    reader = FeedbackReader(LOOPBACK, controller.feedback_port)
    reader.start()
    try:
        reader.wait_newer(0, 1.0)
        controller.hooks.corrupt_feedback("test_value")
        controller.hooks.corrupt_feedback("truncate")
        controller.hooks.corrupt_feedback("message_size")
        deadline = time.monotonic() + 3.0
        while controller.hooks.corrupted_packets < 3 and time.monotonic() < deadline:
            time.sleep(0.01)
        seq = reader.latest_seq()[0]
        reader.wait_newer(seq + 2, 1.0)  # two whole packets after the damage
        stats = reader.stats()
        assert (stats.corrupt, stats.truncated) == (2, 1)
        assert stats.packets > 3
    finally:
        reader.close()
