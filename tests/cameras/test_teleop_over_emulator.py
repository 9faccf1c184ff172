"""The emulator as the whole rig: `stack.teleop --robot nova --camera ...` against an emulator process built on task
R3's scene, the virtual leader doing the task over the V4 protocol, the cameras recorded from its MJPEG streams, and
the emulator's own judge (the task's monitors) scoring what its twin really did."""

import json

from logs import schemas
from logs.reader import LogReader
from sim.nova_controller.process import start_emulator, stop_emulator
from stack.teleop.__main__ import main

from .conftest import LOOPBACK


def test_virtual_teleop_of_r3_over_the_emulator_is_judged_there_and_filmed(tmp_path, capsys):
    # The emulator in its own process, as a controller is its own box: in one interpreter with the stack its 8 ms
    # cycle and renderer were starved on 2 cores and the follower lagged past a press (1 run in 3). Small, slow
    # streams: this test is about the judge and the recording.
    stats_path = tmp_path / "emulator.json"
    process, ports = start_emulator("--task", "R3", "--seed", "0", "--enable-s", "0.05", "--power-on-s", "0.2",
                                    "--cameras-port", "0", "--cameras-size", "96x72", "--cameras-fps", "5",
                                    "--stats-json", str(stats_path))
    config = tmp_path / "nova.toml"
    config.write_text("[nova]\nfeedback_timeout_s = 0.5\nenable_timeout_s = 3.0\n")
    streams = f"http://{LOOPBACK}:{ports['cameras']}"
    try:
        code = main(["--robot", "nova", "--host", LOOPBACK, "--dashboard-port", str(ports["dashboard"]),
                     "--feedback-port", str(ports["feedback"]), "--config", str(config), "--leader", "virtual",
                     "--task", "R3", "--seed", "0", "--episodes", "1", "--out", str(tmp_path / "ds"), "--auto",
                     "--camera", f"head={streams}/head.mjpg", "--camera", f"wrist={streams}/wrist.mjpg",
                     "--json", str(tmp_path / "t.json"), "--quiet"])
    finally:
        assert stop_emulator(process) == 0
    assert code == 0, capsys.readouterr().err
    episode = json.loads((tmp_path / "t.json").read_text())["episodes"][0]
    stats = json.loads(stats_path.read_text())["task"]
    # Judged by the emulator, on its own twin: the presses the leader made happened there. On a quiet machine the
    # whole task succeeds (score 1.0, docs/teleop.md); on a loaded 2-core CI machine the wall-clock follower can lag
    # past a press, so the test holds the judge to what a lag cannot fake: presses registered by the twin's button.
    presses = [event for event in stats["events"] if event.startswith("press:")]
    assert stats["name"] == "R3" and stats["seed"] == 0 and len(presses) >= 2 and stats["score"] >= 0.5, stats
    reader = LogReader(episode["log"])
    for camera in ("head", "wrist"):
        assert len(list(reader.messages([schemas.camera_topic(camera)]))) >= 15, camera  # ~10 s at 5 fps
