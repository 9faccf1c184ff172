"""The execution benchmark runs end to end at toy size (its figures are for a quiet machine, not asserted here)."""

import re
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_execution.py"


def test_benchmark_runs_at_toy_size_and_prints_its_figures():
    result = subprocess.run([sys.executable, str(SCRIPT), "--seconds", "1", "--ik-samples", "5"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    out = result.stdout
    assert len(re.findall(r"p99 +[\d.]+ us \([\d.]+% of the period\)", out)) == 4  # 125 and 500 Hz, +- kinematics
    assert "warm start" in out and "cold start" in out and "differential-IK step" in out
    assert len(re.findall(r"^linear interpolation +: error max", out, re.M)) == 4 and "load average" in out
    assert " 0 fallbacks" in out
