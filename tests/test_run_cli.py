"""`python -m stack.run`: the main job, as a user runs it (a real subprocess)."""

import re
import subprocess
import sys

import pytest


def _run(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "stack.run", *args], capture_output=True, text=True, timeout=timeout)


def test_main_job_runs_headless_and_summarises(tmp_path):
    """The default episode: the shipped ActMem checkpoint on R3, judged by the task, exit 0 whatever it scores."""
    result = _run("--robot", "sim", "--log-dir", str(tmp_path))
    assert result.returncode == 0, result.stderr
    assert "finished after" in result.stdout
    assert re.search(r"^policy: ActMem from \S+/policies/checkpoints/r3_lowdim\.pt \(lowdim, H=20, s=10 at 25 Hz\)$",
                     result.stdout, re.M), result.stdout
    assert re.search(r"^task R3 seed 0 \(ActMem\): (success|failed \(.+\)), score \d/4, events \[", result.stdout,
                     re.M), result.stdout
    assert "servo loop:" in result.stdout and "missed ticks" in result.stdout
    queries = re.search(r"^policy queries: (\d+), p50 [\d.]+ ms, max [\d.]+ ms, inline", result.stdout, re.M)
    chunks = re.search(r"^execution: (\d+) chunks", result.stdout, re.M)
    assert queries and chunks and queries.group(1) == chunks.group(1)  # every chunk was one timed query
    assert "cameras:" in result.stdout and "safety: normal" in result.stdout


def test_help_explains_every_flag():
    result = _run("--help")
    assert result.returncode == 0
    for flag in ["--robot", "--arm", "--config", "--servo-rate", "--max-duration", "--no-cameras", "--camera-rate",
                 "--seed", "--quiet", "--source", "--task", "--checkpoint", "--base-only", "--step-limit"]:
        assert flag in result.stdout


@pytest.mark.parametrize("args, expected", [
    (["--robot", "real"], "invalid choice: 'real'"),
    (["--servo-rate", "fast"], "invalid float value"),
    (["--servo-rate", "-3"], "loop.servo_rate_hz"),
])
def test_bad_flags_name_the_problem(args, expected):
    result = _run(*args)
    assert result.returncode == 2
    assert expected in result.stderr


def test_bad_config_file_names_the_field(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[cameras]\nwidht = 64\n")
    result = _run("--config", str(path))
    assert result.returncode == 2
    assert "cameras.widht" in result.stderr and "did you mean 'width'" in result.stderr
