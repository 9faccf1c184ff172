"""The Nova emulator as its own process, as a controller (and its IP cameras) would be another box: the benchmarks'
one way to start it and read the ports it printed."""

from __future__ import annotations

import subprocess
import sys


def start_emulator(*args: str) -> tuple[subprocess.Popen, dict[str, int]]:
    """`python -m sim.nova_controller` on free ports with `args`; (process, {"dashboard", "feedback"[, "cameras"]})
    from its first line. A process that printed no ports is killed and reported."""
    process = subprocess.Popen([sys.executable, "-m", "sim.nova_controller", "--dashboard-port", "0",
                                "--feedback-port", "0", *args], stdout=subprocess.PIPE, text=True)
    words = process.stdout.readline().replace(",", "").split()
    if "dashboard" not in words:
        process.kill()
        raise SystemExit(f"the emulator did not start (exit {process.wait()})")
    return process, {k: int(words[words.index(k) + 1]) for k in ("dashboard", "feedback", "cameras") if k in words}
