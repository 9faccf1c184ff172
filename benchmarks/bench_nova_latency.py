"""Feedback-to-command latency and jitter through the Nova emulator at 125 Hz, and a soak for lost packets.

The emulator runs as its own process (as a controller would be another box); this process runs the stack's loop:
NovaDriver + safety supervisor + a smooth joint-space motion, paced by the feedback (drivers.dobot.FeedbackClock).
Figures:
- latency, controller side: packet sent -> the ServoJ that follows it received (both socket hops and the whole
  stack tick), measured by the emulator; stack side: packet received -> ServoJ reply received;
- jitter: spread of the ServoJ inter-arrival times at the controller, and the loop's lateness;
- soak: packets received vs expected (RunTime advances 8 ms per packet: a larger step is a lost packet), corrupt or
  misaligned packets, servo ticks missed by the loop and controller cycles that got no command.
Targets on loopback (issue 5): p99 latency < 2 ms; over 10 minutes no packet lost or misaligned, no tick missed.

    python benchmarks/bench_nova_latency.py [--duration 600] [--arm nova5]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the checkout's packages

from sim.nova_controller.process import start_emulator, stop_emulator
from drivers.dobot import FeedbackClock, NovaConfig, NovaDriver
from safety.config import SafetyConfig, WatchdogConfig
from stack.description import arm_spec
from stack.episode import EpisodeSource, run_supervised
from stack.core.proposal import Proposal

PERIOD = 0.008
SAFETY = SafetyConfig(watchdog=WatchdogConfig(feedback_timeout_s=1.0))


class Sway:
    """A smooth motion around home (all joints, 0.15 rad, 5 s period) for `duration` seconds."""

    def __init__(self, home: np.ndarray, duration: float):
        self.home, self.duration = np.asarray(home), duration
        self._phase = np.linspace(0, np.pi, 6)

    def next_target(self, state, tick, t):
        if t > self.duration:
            return None
        ramp = min(t / 1.0, 1.0, max(self.duration - t, 0.0) / 1.0)  # ease in and out over 1 s
        q = self.home + ramp * 0.15 * np.sin(2 * np.pi * t / 5.0 + self._phase) - ramp * 0.15 * np.sin(self._phase)
        return Proposal(np.append(q, 1.0))


class Meter:
    """Observer: per tick, packet reception -> reply to the ServoJ received; and a progress bar."""

    def __init__(self, ticks: int):
        self.latency_ns = np.zeros(ticks + 10, dtype=np.int64)
        self.count = 0
        self.bar = tqdm(total=ticks, unit="tick", mininterval=1.0, desc="servo ticks")

    def on_tick(self, record):
        if self.count < len(self.latency_ns):
            self.latency_ns[self.count] = time.monotonic_ns() - record.state.stamp_ns
        self.count += 1
        if self.count % 125 == 0:
            self.bar.update(125)


def run_time_gaps(driver: NovaDriver) -> dict:
    """Count RunTime steps on every packet the reader publishes (a step > 8 ms = a lost packet)."""
    seen = {"packets": 0, "lost": 0, "last": None}

    def on_packet(view, seq, stamp):
        run_time = int(view["run_time"])
        if seen["last"] is not None and run_time - seen["last"] > round(PERIOD * 1000):
            seen["lost"] += (run_time - seen["last"]) // round(PERIOD * 1000) - 1
        seen["last"] = run_time
        seen["packets"] += 1

    driver.feedback.on_packet = on_packet
    return seen


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=600.0, help="seconds of streaming (default 600: the "
                        "10-minute soak of the target)")
    parser.add_argument("--arm", default="nova5")
    args = parser.parse_args()
    arm = arm_spec(args.arm)
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        stats_path = Path(tmp) / "stats.json"
        process, ports = start_emulator("--arm", arm.name, "--enable-s", "0.1", "--stats-json", str(stats_path))
        dashboard, feedback_port = ports["dashboard"], ports["feedback"]
        try:
            # Watchdogs at 1 s (defaults 0.1 s), so a starved process on a loaded machine shows up as missed ticks
            # and late packets in the figures instead of ending the soak.
            config = NovaConfig(host="127.0.0.1", dashboard_port=dashboard, feedback_port=feedback_port,
                                feedback_timeout_s=1.0)
            driver = NovaDriver(arm, config)
            seen = run_time_gaps(driver)
            ticks = round(args.duration / PERIOD)
            meter, stats, clock = Meter(ticks), [], FeedbackClock(driver.feedback, PERIOD)

            def make_source(supervisor):  # the feedback reader's figures are read before the driver closes
                return EpisodeSource(Sway(arm.home, args.duration), (meter,),
                                     (meter.bar.close, lambda: stats.append(driver.feedback.stats())))

            run = run_supervised(driver, arm, clock, make_source, rate_hz=1 / PERIOD,
                                 max_ticks=ticks + 10, safety=SAFETY)
            report, supervisor, reader = run.report, run.supervisor, stats[0]
        finally:
            stop_emulator(process)
        controller = json.loads(stats_path.read_text())
    stack_ms = meter.latency_ns[: min(meter.count, len(meter.latency_ns))] / 1e6
    timing = report.timing
    print(f"machine: {os.cpu_count()} cores, load {load_before:.2f} before, {os.getloadavg()[0]:.2f} after; "
          f"arm {arm.name}; {report.duration_s:.0f} s streamed at 125 Hz, safety {supervisor.state.value}")
    print(f"latency, controller side (packet sent -> ServoJ received): p50 {controller['latency_p50_ms']:.3f} ms, "
          f"p99 {controller['latency_p99_ms']:.3f} ms ({controller['latency_p99_ms'] / 2.0:.0%} of the 2 ms target), "
          f"max {controller['latency_max_ms']:.3f} ms")
    print(f"latency, stack side (packet received -> ServoJ acknowledged): p50 {np.percentile(stack_ms, 50):.3f} ms, "
          f"p99 {np.percentile(stack_ms, 99):.3f} ms, max {stack_ms.max():.3f} ms")
    print(f"jitter: ServoJ inter-arrival std {controller['interval_std_ms']:.3f} ms at the controller; loop lateness "
          f"p99 {timing.late_p99_s * 1e3:.3f} ms, max {timing.late_max_s * 1e3:.3f} ms; loop work p99 "
          f"{timing.work_p99_s * 1e3:.3f} ms ({timing.work_p99_s / PERIOD:.1%} of the period)")
    print(f"soak: {seen['packets']} packets received, {seen['lost']} lost (RunTime gaps), {reader.corrupt} corrupt, "
          f"{reader.truncated} truncated, {reader.resyncs} resyncs, {reader.reconnects} reconnects")
    print(f"servo ticks: {timing.ticks} run, {timing.missed} missed by the loop, {timing.overruns} overruns; "
          f"{controller['cycles_without_command']} controller cycles without a command, "
          f"{controller['cycles_with_several']} with two or more; {controller['late_cycles']} late emulator cycles; "
          f"{clock.waits_timed_out} ticks started without a fresh packet")


if __name__ == "__main__":
    main()
