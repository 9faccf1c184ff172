"""A loop clock paced by the controller's feedback: each tick starts as soon as its packet has arrived.

With the wall clock alone, a command is based on a packet up to one period old (8 ms) and the loop's phase drifts
against the controller's. Pacing on arrivals keeps feedback-to-command latency at the loop's own work time. A tick
takes the first unused packet that arrived no earlier than half a period before its scheduled time, and gives up
half a period after it (the driver's staleness check then decides whether that is a fault).
"""

from __future__ import annotations

import time

from drivers.dobot.feedback_reader import FeedbackReader


class FeedbackClock:
    simulated = False

    def __init__(self, reader: FeedbackReader, period_s: float = 0.008):
        self.reader = reader
        self.half_ns = round(period_s * 1e9 / 2)
        self._t0_ns = time.monotonic_ns()
        self._used_seq = 0
        self.waits_timed_out = 0  # ticks that started without a new packet

    def now_ns(self) -> int:
        return time.monotonic_ns() - self._t0_ns

    def sleep_until(self, t_ns: int) -> None:
        earliest = t_ns - self.half_ns + self._t0_ns
        deadline = t_ns + self.half_ns + self._t0_ns
        seq, stamp = self.reader.latest_seq()
        while not (seq > self._used_seq and stamp >= earliest):
            remaining = deadline - time.monotonic_ns()
            if remaining <= 0:
                self.waits_timed_out += 1
                return
            seq, stamp = self.reader.wait_newer(max(seq, self._used_seq), remaining / 1e9)
        self._used_seq = seq
