"""A recording process killed with SIGKILL mid-episode loses at most its last second; our reader reads the rest."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from logs import schemas
from logs.reader import LogReader

CHILD = Path(__file__).with_name("record_until_killed.py")


def test_sigkill_mid_episode_loses_at_most_the_last_second(tmp_path):
    path = tmp_path / "killed.mcap"
    child = subprocess.Popen([sys.executable, str(CHILD), str(path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True)
    try:
        line = child.stdout.readline()
        assert line.strip() == "recording", child.stderr.read()
        time.sleep(2.5)
        assert child.poll() is None, "the recording process ended by itself"
        killed_at_ns = time.time_ns()
        os.kill(child.pid, signal.SIGKILL)
        child.wait(timeout=10)
    finally:
        if child.poll() is None:
            child.kill()
    assert child.returncode == -signal.SIGKILL

    reader = LogReader(path)
    ticks, wall = [], []
    frames = 0
    for message in reader.messages([schemas.SERVO, schemas.camera_topic("head")]):
        if message.topic == schemas.SERVO:
            ticks.append(reader.decode(message)["tick"])
            wall.append(message.log_time_ns)
        else:
            frames += 1
    assert not reader.complete  # no footer: the writer never finished
    assert reader.metadata["episode"]["task"] == "endless"
    assert ticks == list(range(len(ticks)))  # every tick up to the cut, none missing
    lost_s = (killed_at_ns - wall[-1]) / 1e9
    print(f"lost {lost_s:.3f} s, {len(ticks)} ticks, {frames} frames; {reader.problem}")
    assert 0 <= lost_s <= 1.0, f"lost the last {lost_s:.2f} s"
    assert len(ticks) >= 125 * 1.5  # 2.5 s of real-time recording, all but the last second (or less) kept
    assert frames >= 10 and abs(frames - np.ceil(len(ticks) / 12)) <= 3  # frames kept along with the ticks
