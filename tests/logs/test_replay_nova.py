"""Replay through the Nova emulator: the same log, streamed over the real V4 TCP protocol to `sim.nova_controller`."""

import numpy as np
import pytest

from logs.episode import load_episode
from sim.nova_controller.process import start_emulator, stop_emulator
from stack.replay import main


@pytest.fixture
def emulator():
    process, ports = start_emulator()
    try:
        yield str(ports["dashboard"]), str(ports["feedback"])
    finally:
        stop_emulator(process, timeout=10)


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
