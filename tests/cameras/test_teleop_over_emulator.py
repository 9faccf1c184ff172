"""The emulator as the whole rig: `stack.teleop --robot nova --camera ...` against an emulator process built on task
R3's scene, the virtual leader doing the task over the V4 protocol, the cameras recorded from its MJPEG streams, and
the emulator's own judge (the task's monitors) scoring what its twin really did."""

import json

import pytest

from logs import schemas
from logs.reader import LogReader
from sim.nova_controller.process import start_emulator, stop_emulator
from stack.teleop.__main__ import main
from tests import loaded_machine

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
    # Timeouts for a loaded machine, and no table clearance beyond contact: at R3's button the wall-clock follower's
    # stopping path came within 8 mm of the table in 2 first attempts of 7 on a quiet VM, within 3-4 mm with two CPU
    # hogs beside it (docs/teleop.md), a protective stop this test is not about (tests/safety/ are); after it the
    # next attempt plays another seed than the scene's.
    config.write_text(loaded_machine.NOVA_TOML + "[safety.watchdog]\nfeedback_timeout_s = 0.5\n"
                      "[safety.collision]\ntable_distance = 0.0\n")
    streams = f"http://{LOOPBACK}:{ports['cameras']}"
    try:
        code = main(["--robot", "nova", "--host", LOOPBACK, "--dashboard-port", str(ports["dashboard"]),
                     "--feedback-port", str(ports["feedback"]), "--config", str(config), "--leader", "virtual",
                     "--task", "R3", "--seed", "0", "--episodes", "1", "--out", str(tmp_path / "ds"), "--auto",
                     "--camera", f"head={streams}/head.mjpg", "--camera", f"wrist={streams}/wrist.mjpg",
                     "--json", str(tmp_path / "t.json"), "--quiet"])
    finally:
        assert stop_emulator(process) == 0
    attempts = json.loads((tmp_path / "t.json").read_text())["episodes"]
    emulator = json.loads(stats_path.read_text())
    try:
        judged_and_filmed(code, attempts, emulator["task"], capsys.readouterr().err)
    except AssertionError:
        skip_if_no_real_time(attempts, emulator)
        raise


def judged_and_filmed(code: int, attempts: list[dict], judge: dict, err: str) -> None:
    assert code == 0, (err, attempts)
    # Judged by the emulator, on its own twin: the presses the leader made happened there. On a quiet machine the
    # whole task succeeds (score 1.0, docs/teleop.md); on a loaded 2-core CI machine the wall-clock follower can lag
    # past a press, so the test holds the judge to what a lag cannot fake: presses registered by the twin's button.
    presses = [event for event in judge["events"] if event.startswith("press:")]
    assert judge["name"] == "R3" and judge["seed"] == 0 and len(presses) >= 2 and judge["score"] >= 0.5, judge
    reader = LogReader(attempts[-1]["log"])
    for camera in ("head", "wrist"):
        assert len(list(reader.messages([schemas.camera_topic(camera)]))) >= 15, camera  # ~10 s at 5 fps


def skip_if_no_real_time(attempts: list[dict], emulator: dict) -> None:
    """A wall-clock run judges nothing on a machine that cannot keep time: with two CPU hogs on this 2-core VM the
    servo loop missed 25-50 % of its ticks (late by up to 0.5 s) and the emulator's 8 ms cycle fell behind 150-500
    times; on a quiet VM, or with one hog, < 1 % and 20-30. A failure there is the machine's: a skip says so."""
    missed = max((a["missed_ticks"] / max(a["ticks"], 1) for a in attempts), default=0.0)
    if missed > 0.1 or emulator["late_cycles"] > 100:
        pytest.skip(f"this machine did not keep real time: the servo loop missed {missed:.0%} of its ticks, the "
                    f"emulator's cycle was late {emulator['late_cycles']} times")
