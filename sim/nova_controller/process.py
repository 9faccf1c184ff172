"""The Nova emulator as its own process, as a controller (and its IP cameras) would be another box: one way for
benchmarks and tests to start `python -m sim.nova_controller`, read the ports it printed and stop it.

Its own process means its own interpreter lock: the 8 ms control cycle, the judge and the camera renderer are then
not starved by the stack under test, which in one interpreter made wall-clock runs on 2 cores lag past events."""

from __future__ import annotations

import signal
import subprocess
import sys


def start_emulator(*args: str) -> tuple[subprocess.Popen, dict[str, int]]:
    """`python -m sim.nova_controller` on free ports with `args`; (process, {"dashboard", "feedback"[, "cameras"]})
    from its first line. A process that printed no ports is killed and a RuntimeError names its exit status."""
    process = subprocess.Popen([sys.executable, "-m", "sim.nova_controller", "--dashboard-port", "0",
                                "--feedback-port", "0", *args], stdout=subprocess.PIPE, text=True)
    words = process.stdout.readline().replace(",", "").split()
    if "dashboard" not in words:
        process.kill()
        raise RuntimeError(f"the emulator did not start (exit {process.wait()}; its stderr is above)")
    return process, {k: int(words[words.index(k) + 1]) for k in ("dashboard", "feedback", "cameras") if k in words}


def stop_emulator(process: subprocess.Popen, timeout: float = 30.0) -> int:
    """SIGTERM (the emulator then writes its --stats-json) and wait; its exit status."""
    if process.poll() is None:
        process.send_signal(signal.SIGTERM)
    try:
        return process.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()
        raise
