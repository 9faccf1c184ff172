"""`python -m stack.replay`: a log's approved targets streamed again through safety, recorded, compared."""

import subprocess
import sys

import cv2
import numpy as np
import pytest

from logs.compare import compare
from logs.episode import load_episode
from stack.replay import main


@pytest.fixture(scope="module")
def original(tmp_path_factory, record):
    path = tmp_path_factory.mktemp("orig") / "episode.mcap"
    record(path, ticks=200, cameras=False)
    return path


def _replayed_log(output: str):
    return next(line.split(": ", 1)[1] for line in output.splitlines() if line.startswith("log: "))


def test_replay_on_the_twin_reproduces_the_original(original, tmp_path, capsys):
    code = main([str(original), "--robot", "sim", "--log-dir", str(tmp_path), "--tolerance", "1e-9"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "within tolerance" in out and "200 ticks compared (original 200, replay 200)" in out
    source, replayed = load_episode(original), load_episode(_replayed_log(out))
    np.testing.assert_array_equal(replayed.ticks.proposed, source.ticks.approved)  # it streamed the recorded targets
    np.testing.assert_allclose(replayed.ticks.q, source.ticks.q, atol=1e-9)  # the same physics, the same path
    assert replayed.info("replay_of") == str(original) and replayed.complete
    plot = cv2.imread(str(tmp_path / next(p.name for p in tmp_path.iterdir()) / "replay.png"))
    assert plot is not None and plot.shape[0] > 7 * 100  # one panel per joint and the gripper


def test_a_replay_beyond_tolerance_exits_non_zero(original, tmp_path, capsys):
    # a slower safety envelope: the supervisor clamps the recorded steps, the arm lags behind the original
    code = main([str(original), "--log-dir", str(tmp_path), "--speed-scale", "0.2", "--plot", str(tmp_path / "p.png")])
    out = capsys.readouterr().out
    assert code == 1 and "BEYOND tolerance" in out
    assert (tmp_path / "p.png").is_file()


def test_the_cli_names_bad_input(tmp_path):
    result = subprocess.run([sys.executable, "-m", "stack.replay", str(tmp_path / "missing.mcap")],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and "missing.mcap: log file not found" in result.stderr
    result = subprocess.run([sys.executable, "-m", "stack.replay", "--help"], capture_output=True, text=True,
                            timeout=60)
    for flag in ["--robot", "--tolerance", "--speed-scale", "--log-dir", "--plot", "--host"]:
        assert flag in result.stdout


def test_comparison_reports_rms_and_max_per_joint():
    rng = np.random.default_rng(1)
    original = rng.normal(size=(50, 7))
    offset = np.array([0.0, 0.01, 0.0, -0.02, 0.0, 0.0, 0.1])
    c = compare(original, original + offset, tuple(f"j{i}" for i in range(7)))
    np.testing.assert_allclose(c.rms, np.abs(offset))
    np.testing.assert_allclose(c.max, np.abs(offset))
    assert c.joint_max == pytest.approx(0.02)
    assert c.within(0.0201, 0.1001) and not c.within(0.019, 0.1001) and not c.within(0.0201, 0.09)
    assert c.within(0.0201)  # without a gripper tolerance the gripper is reported, not judged
    short = compare(original, original[:30], tuple(f"j{i}" for i in range(7)))
    assert short.ticks == 30 and not short.within(1.0, 1.0)  # a replay cut short never passes
