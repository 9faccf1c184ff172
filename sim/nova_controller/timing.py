"""What the emulator measures about its client: feedback-to-command latency and ServoJ commands per cycle.

Latency is taken on the controller's side of the wire: from sending a packet to receiving the ServoJ that follows
it, so it includes both socket hops and the client's whole loop. Arrays grow in blocks; nothing per tick but a store.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ServoTiming:
    cycles: int  # feedback packets sent while a client was streaming
    servo_commands: int
    latency_p50_ms: float
    latency_p99_ms: float
    latency_max_ms: float
    interval_std_ms: float  # jitter: spread of the time between successive ServoJ arrivals
    cycles_without_command: int  # a servo tick missed
    cycles_with_several: int  # two commands for one packet (the client ran late, then caught up)

    def as_dict(self) -> dict:
        return self.__dict__.copy()


class ServoTimer:
    def __init__(self, capacity: int = 1 << 14):
        self._latency = np.zeros(capacity, dtype=np.int64)
        self._arrival = np.zeros(capacity, dtype=np.int64)
        self.count = 0
        self._last_send_ns = 0
        self._in_cycle = 0
        self.cycles = 0
        self.zero_cycles = 0
        self.multi_cycles = 0
        self._pending_zero = 0  # empty cycles since the last command: misses only if the stream goes on
        self._streaming = False

    def packet_sent(self, t_ns: int) -> None:
        """Close the cycle of the previous packet and open this one's."""
        if self._streaming:
            self.cycles += 1
            self._pending_zero += self._in_cycle == 0
            self.multi_cycles += self._in_cycle > 1
        self._last_send_ns, self._in_cycle = t_ns, 0

    def servo_received(self, t_ns: int) -> None:
        if self.count == len(self._latency):
            self._latency = np.concatenate([self._latency, np.zeros_like(self._latency)])
            self._arrival = np.concatenate([self._arrival, np.zeros_like(self._arrival)])
        self._latency[self.count] = t_ns - self._last_send_ns
        self._arrival[self.count] = t_ns
        self.count += 1
        self._in_cycle += 1
        self.zero_cycles += self._pending_zero
        self._pending_zero = 0
        self._streaming = True

    def stream_ended(self) -> None:
        """The client stopped streaming (Stop, fault, disconnect): idle cycles after this are not misses."""
        self._streaming = False
        self._pending_zero = 0

    def summary(self) -> ServoTiming:
        latency = self._latency[: self.count] / 1e6
        intervals = np.diff(self._arrival[: self.count]) / 1e6
        return ServoTiming(
            cycles=self.cycles,
            servo_commands=self.count,
            latency_p50_ms=float(np.percentile(latency, 50)) if self.count else 0.0,
            latency_p99_ms=float(np.percentile(latency, 99)) if self.count else 0.0,
            latency_max_ms=float(latency.max()) if self.count else 0.0,
            interval_std_ms=float(intervals.std()) if len(intervals) > 1 else 0.0,
            cycles_without_command=self.zero_cycles,
            cycles_with_several=self.multi_cycles,
        )
