"""`python -m stack.run` records every episode to an MCAP log by default (a real subprocess, as a user runs it)."""

import re
import subprocess
import sys

from logs import schemas
from logs.episode import load_episode
from logs.reader import LogReader
from logs.training import training_arrays


def _run(*args, cwd):
    return subprocess.run([sys.executable, "-m", "stack.run", *args], capture_output=True, text=True, timeout=180,
                          cwd=cwd)


def test_main_job_writes_a_log_and_prints_its_path(tmp_path):
    result = _run("--robot", "sim", "--log-dir", str(tmp_path / "logs"), "--camera-rate", "5", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    match = re.search(r"^log: (\S+) \((\d+) messages, 0 dropped\)$", result.stdout, re.M)
    assert match, result.stdout
    path = match.group(1)
    assert re.fullmatch(rf"{tmp_path}/logs/\d{{8}}T\d{{6}}\.\d{{3}}Z_sim/episode\.mcap", path)
    ticks = int(re.search(r"(\d+) ticks at 125 Hz", result.stdout).group(1))
    reader = LogReader(path)
    counts = {}
    for message in reader.messages():
        counts[message.topic] = counts.get(message.topic, 0) + 1
    assert sum(counts.values()) == int(match.group(2))
    assert counts[schemas.SERVO] == counts[schemas.JOINT_STATES] == ticks
    assert counts[schemas.camera_topic("head")] == counts[schemas.camera_topic("wrist")] > 0
    assert counts[schemas.CHUNK] > 0 and counts[schemas.EXECUTED] > counts[schemas.CHUNK]  # chunks and steps
    assert reader.complete
    arrays = training_arrays(load_episode(path), horizon=4)
    assert len(arrays["executed"]) == counts[schemas.EXECUTED] == len(arrays["images_head"])
    assert len(arrays["policy_chunks"]) == counts[schemas.CHUNK]
    assert reader.metadata["outcome"]["finished"] == "True"
    assert reader.metadata["outcome"]["safety_state"] == "normal"
    assert reader.metadata["episode"]["robot"] == "sim"


def test_no_log_writes_nothing(tmp_path):
    result = _run("--robot", "sim", "--no-log", "--no-cameras", "--max-duration", "1", cwd=tmp_path)
    # cut at 1 s, then the controlled stop streams the arm to rest (a few more ticks)
    assert "stopped after 1." in result.stdout and "episode reached its limit" in result.stdout
    assert "log:" not in result.stdout
    assert list(tmp_path.iterdir()) == []


def test_an_unwritable_log_dir_is_a_clear_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    result = _run("--robot", "sim", "--no-cameras", "--log-dir", str(blocker), cwd=tmp_path)
    assert result.returncode == 1
    assert "cannot create the log" in result.stderr and "--log-dir" in result.stderr
