"""The recording benchmark runs end to end at toy size (its figures are for a quiet machine, not asserted here)."""

import re
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_recording.py"


def test_benchmark_runs_at_toy_size_and_prints_its_figures():
    result = subprocess.run([sys.executable, str(SCRIPT), "--seconds", "1", "--width", "64", "--height", "48",
                             "--fps", "10"], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    out = result.stdout
    assert re.search(r"recorded 1 s: 12[56] ticks at 125 Hz, \d+ frames", out), out
    assert "0 dropped" in out
    for figure in ["writer thread:", "recorder costs", "servo work p99:", "servo lateness p99:", "load average"]:
        assert figure in out
