"""Replay through the Nova emulator: the same log, streamed over the real V4 TCP protocol to `sim.nova_controller`."""

import signal
import subprocess
import sys

import numpy as np
import pytest

from logs.episode import load_episode
from stack.replay import main


@pytest.fixture
def emulator():
    process = subprocess.Popen([sys.executable, "-m", "sim.nova_controller", "--dashboard-port", "0",
                                "--feedback-port", "0"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = process.stdout.readline()
        assert "dashboard" in line, process.stderr.read()
        words = line.replace(",", "").split()
        yield words[words.index("dashboard") + 1], words[words.index("feedback") + 1]
    finally:
        process.send_signal(signal.SIGTERM)
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()


def test_replay_through_the_nova_emulator_tracks_the_twin_log(tmp_path, record, emulator, capsys):
    original = tmp_path / "original.mcap"
    record(original, ticks=200)
    dashboard, feedback = emulator
    code = main([str(original), "--robot", "nova", "--host", "127.0.0.1", "--dashboard-port", dashboard,
                 "--feedback-port", feedback, "--log-dir", str(tmp_path / "replays"), "--tolerance", "0.1"])
    out = capsys.readouterr().out
    assert code == 0, out
    # real time over TCP on 2 shared cores: a loaded machine lags by up to a degree or so (quiet: ~0.01 deg), so
    # the test holds the replay to 0.1 rad; the figures on a quiet machine belong to a benchmark run
    assert "within tolerance 0.1 rad" in out and "200 ticks compared (original 200, replay 200)" in out
    replayed = load_episode(next(line[5:] for line in out.splitlines() if line.startswith("log: ")))
    source = load_episode(original)
    np.testing.assert_array_equal(replayed.ticks.proposed, source.ticks.approved)
    assert replayed.info("robot") == "nova" and replayed.complete
    assert np.abs(replayed.ticks.q[:, :6] - source.ticks.q[:, :6]).max() < 0.1
