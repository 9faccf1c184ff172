"""CAN path figures: a 500 Hz servo tick through the full supervisor and the CiA 402 bus (virtual nodes on the twin).

Prints, for the scripted motion at 500 Hz with SYNC on the wall clock (as on a real bus): the control path's p50/p99
per tick (read_state + executor + supervisor + RPDOs, what the loop's TickTimer measures), and the servo thread's
CPU time for the same span (the work without preemption by other jobs or the in-process nodes), against the 1 ms budget
(50 % of the period), for the lookahead checked every tick and at 125 Hz (safety.collision.lookahead_rate_hz), plus
the SYNC -> TPDO round trip, the whole process's CPU per tick (servo thread, the virtual nodes and the bus threads)
and the frames per tick. Usage: .venv/bin/python benchmarks/bench_can.py [--seconds S]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from drivers.can import CanConfig
from safety.config import CollisionConfig, SafetyConfig
from sim.clock import RealTimeTwinClock, TwinClock
from sim.twin import Twin
from sim.twin_driver import TwinDriver
from stack.can_robot import build_can_robot
from stack.description import arm_spec
from stack.episode import chunk_execution, run_supervised
from stack.execution.config import ExecutionConfig
from stack.execution.motion import demo_waypoints
from stack.execution.scripted import ScriptedChunkSource

RATE = 500.0


class _CpuTimed:
    """The loop's view of the driver, noting the servo thread's CPU time at each tick's read_state; as an observer
    (called after the supervisor has sent) it records the tick's CPU time: the work itself, without the time other
    processes and threads (the in-process nodes) took the core or the GIL away."""

    def __init__(self, driver):
        self.driver, self.t0, self.cpu = driver, 0.0, []
        self.process_cpu = [0.0, 0.0]  # the whole process's CPU time at the first tick's start and the last's end

    def read_state(self):
        self.t0 = time.thread_time()
        if not self.cpu:
            self.process_cpu[0] = time.process_time()
        return self.driver.read_state()

    def on_tick(self, record) -> None:
        self.cpu.append(time.thread_time() - self.t0)
        self.process_cpu[1] = time.process_time()

    def __getattr__(self, name):
        return getattr(self.driver, name)


def run(seconds: float, lookahead_rate: float, pace: str, channel: str, bus: bool = True) -> dict:
    """One episode; `bus` False: the same loop straight into the twin (TwinDriver, paced like the bus), the baseline."""
    arm = arm_spec("nova5")
    if bus:
        driver, clock, twin = build_can_robot(arm, CanConfig(channel=channel, pace=pace), RATE, Twin(arm))
    else:
        twin = Twin(arm)
        driver, clock = TwinDriver(twin), RealTimeTwinClock(twin) if pace == "wall" else TwinClock(twin)
        clock.late = 0
    safety = SafetyConfig(collision=CollisionConfig(lookahead_rate_hz=lookahead_rate))
    ex = ExecutionConfig()
    timed = _CpuTimed(driver)  # the loop's (and the supervisor's) view of the driver
    run = run_supervised(timed, arm, clock, lambda supervisor: chunk_execution(  # the executor proposes its lookahead
        arm, ex, RATE, ScriptedChunkSource(arm, demo_waypoints(arm), ex), supervisor).episode_source(),
        rate_hz=RATE, max_ticks=round(seconds * RATE), safety=safety, observers=(timed,))
    report, supervisor = run.report, run.supervisor
    process_cpu = timed.process_cpu[1] - timed.process_cpu[0]
    t, cpu = report.timing, np.array(timed.cpu) * 1e3
    return {"p50_ms": t.work_p50_s * 1e3, "p99_ms": t.work_p99_s * 1e3, "max_ms": t.work_max_s * 1e3,
            "cpu_p50_ms": float(np.percentile(cpu, 50)), "cpu_p99_ms": float(np.percentile(cpu, 99)),
            "ticks": report.ticks, "process_cpu_ms": process_cpu / max(1, len(timed.cpu)) * 1e3,
            "late": clock.late, "wall": report.wall_s, "every": supervisor.ahead.every, "state": supervisor.state.value}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--pace", choices=["wall", "simulated"], default="wall")
    args = parser.parse_args()
    budget = 0.5 / RATE * 1e3
    print(f"CAN path at {RATE:g} Hz, SYNC paced {args.pace}, scripted motion, {args.seconds:g} s; budget "
          f"p99 < {budget:.2f} ms (50 % of the period)")
    for k, (rate, bus) in enumerate(((125.0, False), (RATE, True), (125.0, True))):
        r = run(args.seconds, rate, args.pace, f"bench-can-{k}", bus)
        verdict = "meets" if r["p99_ms"] < budget else "MISSES"
        cpu_verdict = "meets" if r["cpu_p99_ms"] < budget else "MISSES"
        print(f"  {'CAN bus' if bus else 'twin, no bus'}, lookahead at {rate:3.0f} Hz (every {r['every']}): tick wall "
              f"p50 {r['p50_ms']:.3f} ms, p99 {r['p99_ms']:.3f} ms ({verdict}), max {r['max_ms']:.3f} ms; tick CPU p50 "
              f"{r['cpu_p50_ms']:.3f} ms, p99 {r['cpu_p99_ms']:.3f} ms ({cpu_verdict}); process CPU "
              f"{r['process_cpu_ms']:.2f} ms a tick; {r['ticks']} ticks, "
              f"{r['late']} late TPDO sets, {r['wall']:.1f} s wall, supervisor {r['state']}")
    print(f"  load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs (other jobs' load shows up in every p99)")
    n = len(CanConfig().all_ids)
    bits = 47 + n * 3 * 95  # standard frames without stuffing: SYNC, and per node an RPDO and two TPDOs of 6 bytes
    print(f"  frames per tick: 1 SYNC + {n} RPDO + {2 * n} TPDO (6 bytes each): {bits} bits, {bits / 1e3:.2f} ms of a "
          f"1 Mbit/s bus before bit stuffing ({bits / 1e3 / (1e3 / RATE):.0%} of the period; docs/can.md)")


if __name__ == "__main__":
    main()
