"""Camera capture beside the servo loop: capture-to-observation latency, and the servo loop's lateness with two
640x480 30 fps MJPEG streams open against the same episode without them.

The emulator runs as its own process (a controller and two IP cameras would be other boxes), serving its twin's head
and wrist cameras over HTTP; this process runs the stack's loop (NovaDriver + supervisor + the scripted motion, wall
clock at 125 Hz) with an observer asking the CameraSet for an observation every 5 ticks (25 Hz, the policy's rate).
Figures:
- capture-to-observation: age of each frame when an observation takes it (grabbed by the capture thread -> taken
  by the servo thread), and the decode rate of each stream;
- servo lateness p50/p99/max and missed ticks, with and without the streams, in the same run of this script.

    python benchmarks/bench_cameras.py [--size 640x480] [--fps 30] [--repeats 1]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the checkout's packages

from sim.nova_controller.process import start_emulator, stop_emulator  # noqa: E402
from drivers.cameras import CameraConfig, CameraSet, CameraStale, OpenCVCamera  # noqa: E402
from drivers.dobot import NovaConfig, NovaDriver  # noqa: E402
from safety.config import SafetyConfig, WatchdogConfig  # noqa: E402
from stack.core.clock import WallClock  # noqa: E402
from stack.description import arm_spec  # noqa: E402
from stack.episode import run_supervised  # noqa: E402
from stack.execution.motion import ScriptedMotion, demo_waypoints  # noqa: E402

SAFETY = SafetyConfig(watchdog=WatchdogConfig(feedback_timeout_s=1.0))


def emulator(size: str, fps: float, cameras: bool = True) -> tuple[subprocess.Popen, dict[str, int]]:
    streams = ["--cameras-port", "0", "--cameras-size", size, "--cameras-fps", str(fps)] if cameras else []
    return start_emulator(*streams, "--power-on-s", "0.2", "--enable-s", "0.05")


def lateness(timing) -> str:
    return (f"lateness p50 n/a, p99 {timing.late_p99_s * 1e3:.2f} ms, max {timing.late_max_s * 1e3:.2f} ms, "
            f"{timing.missed} missed of {timing.ticks} ticks").replace("p50 n/a, ", "")


class Observe:
    """Every 5 ticks: an observation from the newest frames (the policy's query), each frame's age recorded."""

    def __init__(self, cameras: CameraSet | None):
        self.cameras, self.ages_ms, self.refused = cameras, [], 0

    def on_tick(self, record) -> None:
        if self.cameras is None or record.tick % 5:
            return
        try:
            self.cameras.observe()
        except CameraStale:
            self.refused += 1
            return
        self.ages_ms.extend(1e3 * a for a in self.cameras.last_ages_s.values())


def episode(ports: dict[str, int], cameras: CameraSet | None):
    arm = arm_spec("nova5")
    driver = NovaDriver(arm, NovaConfig(host="127.0.0.1", dashboard_port=ports["dashboard"],
                                        feedback_port=ports["feedback"], feedback_timeout_s=1.0))
    observer = Observe(cameras)
    run = run_supervised(driver, arm, WallClock(), lambda s: ScriptedMotion(arm, demo_waypoints(arm)), rate_hz=125.0,
                         max_ticks=125 * 30, safety=SAFETY, observers=(observer,))
    return run.report.timing, observer


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--size", default="640x480")
    parser.add_argument("--fps", type=float, default=30.0)
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args()
    for repeat in range(args.repeats):
        process, ports = emulator(args.size, args.fps, cameras=False)
        try:
            timing, _ = episode(ports, None)
            print(f"[{repeat}] emulator without cameras: {lateness(timing)}", flush=True)
        finally:
            stop_emulator(process)
    process, ports = emulator(args.size, args.fps)
    try:
        for repeat in range(args.repeats):
            t0, cpu0 = time.monotonic(), time.process_time()
            timing, _ = episode(ports, None)
            share = (time.process_time() - cpu0) / (time.monotonic() - t0)
            print(f"[{repeat}] emulator rendering its cameras, no stream open here: {lateness(timing)}; this process "
                  f"{share:.0%} of a core", flush=True)
            url = f"http://127.0.0.1:{ports['cameras']}/" + "{}.mjpg"
            cameras = CameraSet([OpenCVCamera(CameraConfig(n, url.format(n))) for n in ("head", "wrist")])
            cameras.start(first_frame_s=10.0)
            counts0, t0, cpu0 = {n: c.frames for n, c in cameras.cameras.items()}, time.monotonic(), time.process_time()
            timing, observer = episode(ports, cameras)
            elapsed, cpu = time.monotonic() - t0, time.process_time() - cpu0
            rates = {n: (c.frames - counts0[n]) / elapsed for n, c in cameras.cameras.items()}
            decoded = sum(c.frames - counts0[n] for n, c in cameras.cameras.items())
            cameras.close()
            ages = np.array(observer.ages_ms)
            print(f"[{repeat}] with two {args.size} {args.fps:g} fps streams open here: {lateness(timing)}", flush=True)
            print(f"[{repeat}] capture-to-observation age: p50 {np.percentile(ages, 50):.1f} ms, p99 "
                  f"{np.percentile(ages, 99):.1f} ms, max {ages.max():.1f} ms over {len(ages)} frames; "
                  f"{observer.refused} observations refused (stale); decoded "
                  + ", ".join(f"{n} {r:.1f} fps" for n, r in rates.items()), flush=True)
            print(f"[{repeat}] this process: {cpu / elapsed:.0%} of a core over the episode with the streams open "
                  f"(loop + capture threads), {decoded} frames decoded", flush=True)
    finally:
        stop_emulator(process)
    return 0


if __name__ == "__main__":
    sys.exit(main())
