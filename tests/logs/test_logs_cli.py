"""`python -m logs`: info, add, arrays, lerobot — the dataset tools as a user runs them."""

import json
import subprocess
import sys

from logs.__main__ import main


def test_info_add_arrays_and_lerobot_from_the_command_line(tmp_path, record, capsys):
    log = tmp_path / "run.mcap"
    record(log, ticks=80, cameras=True, camera_every=6)
    result = subprocess.run([sys.executable, "-m", "logs", "info", str(log)], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr
    assert f"{log}: complete" in result.stdout and "/robot/joint_states" in result.stdout
    assert "task=sway" in result.stdout
    assert main(["add", str(tmp_path / "ds"), str(log)]) == 0
    assert "episodes/episode_000000.mcap: 13 steps, 80 ticks" in capsys.readouterr().out
    assert main(["arrays", str(tmp_path / "ds"), "--image-size", "32x24", "--horizon", "5"]) == 0
    assert (tmp_path / "ds" / "arrays" / "episode_000000.npz").is_file()
    assert main(["lerobot", str(tmp_path / "ds"), str(tmp_path / "lr")]) == 0
    assert json.loads((tmp_path / "lr" / "meta" / "info.json").read_text())["total_frames"] == 13


def test_bad_input_is_named(tmp_path, capsys):
    assert main(["add", str(tmp_path / "ds"), str(tmp_path / "nope.mcap")]) == 2
    assert "nope.mcap: log file not found" in capsys.readouterr().err
    result = subprocess.run([sys.executable, "-m", "logs", "arrays", str(tmp_path), "--image-size", "big"],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and "'big' is not WIDTHxHEIGHT" in result.stderr
