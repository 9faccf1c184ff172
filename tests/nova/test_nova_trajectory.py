"""The same episode through the emulated Nova over TCP and directly on the twin gives the same trajectory.

Two comparisons (tolerances also in docs/nova-tcp.md):
- exact: with the emulator in lockstep (physics advances one period per ServoJ, so machine load cannot shift a
  command to another physics cycle), the protocol path (supervisor -> ServoJ in degrees -> emulator -> twin) must
  reproduce the direct twin's joint trajectory within 1e-6 rad at every tick;
- real time: `python -m stack.run --robot nova` against the emulator process, paced by its 125 Hz feedback, logs a
  trajectory within 0.5 deg of the `--robot sim` trajectory at every tick, allowing it to run up to 25 ticks (0.2 s)
  early or late (a loaded machine delays a few commands by a cycle or more), and with a median tick-by-tick error
  under 0.1 deg (measured: about 0.0001 deg at load 5 on the 2 cores of 16 Dec; up to 0.033 deg on the slower,
  noisier VM of 21 Dec, where the wall-clock loop missed ~90 of 746 ticks even at load 1).
"""

import subprocess
import sys
from pathlib import Path

import numpy as np

from drivers.dobot import FeedbackClock, NovaConfig, NovaDriver
from logs.episode import load_episode
from safety.config import SafetyConfig, WatchdogConfig
from safety.supervisor import SafetySupervisor
from sim.clock import TwinClock
from sim.nova_controller import ControllerConfig, NovaController
from sim.nova_controller.process import start_emulator, stop_emulator
from sim.twin import Twin
from sim.twin_driver import TwinDriver
from stack.description import arm_spec
from stack.loop import ControlLoop
from stack.execution.motion import ScriptedMotion, Waypoint

PERIOD = 0.008
# Feedback watchdogs at 0.5 s (defaults 0.1 s) for both runs alike: the shared 2-core test machine can starve the
# emulator that long; the defaults are for a real controller.
RELAXED = SafetyConfig(watchdog=WatchdogConfig(feedback_timeout_s=0.5))
RELAXED_TOML = "[nova]\nfeedback_timeout_s = 0.5\n[safety.watchdog]\nfeedback_timeout_s = 0.5\n"
EXACT_RAD = 1e-6
TUBE_RAD = np.radians(0.5)  # 0.25 until 21 Dec 2026; this VM, quiet (load ~1), put 0.25-0.35 deg at peak speed in 5
# of 6 runs, with the code of then and of before (its wall-clock Nova loop missed ~90 of 746 ticks)
TUBE_TICKS = 25
MEDIAN_RAD = np.radians(0.1)  # 0.02 until 21 Dec 2026; this VM gave 0.033 deg in one of three runs (see TUBE_RAD)


class Recorder:
    def __init__(self):
        self.records = []

    def on_tick(self, record):
        self.records.append(record)


def waypoints(arm):
    out = arm.home + np.array([0.35, -0.2, 0.25, -0.1, 0.1, 0.3])
    return [Waypoint(tuple(out), gripper=0.0), Waypoint(tuple(arm.home), gripper=1.0)]


def run(driver, arm, clock):
    recorder = Recorder()
    supervisor = SafetySupervisor(arm, driver, PERIOD, RELAXED)
    supervisor.start(driver.read_state())
    report = ControlLoop(driver, supervisor, ScriptedMotion(arm, waypoints(arm)), clock, 125.0, (recorder,)).run(2000)
    assert report.finished and supervisor.state.value == "normal", supervisor.events
    return recorder.records


def test_the_protocol_path_reproduces_the_direct_twin_exactly():
    arm = arm_spec("nova5")
    twin = Twin(arm)
    with TwinDriver(twin) as direct:
        direct.enable()
        reference = run(direct, arm, TwinClock(twin))
    with NovaController(ControllerConfig(dashboard_port=0, feedback_port=0, enable_s=0.02, lockstep=True)) as c:
        config = NovaConfig(host="127.0.0.1", dashboard_port=c.dashboard_port, feedback_port=c.feedback_port,
                            feedback_timeout_s=0.5)
        with NovaDriver(arm, config) as nova:
            nova.enable()
            streamed = run(nova, arm, FeedbackClock(nova.feedback, PERIOD))
        emulated = np.array(c.lockstep_trajectory)
    assert len(streamed) == len(reference)
    sent = np.array([r.approved.q for r in streamed])
    np.testing.assert_allclose(sent, [r.approved.q for r in reference], atol=1e-12)  # same targets approved
    measured = np.array([r.state.q for r in reference[1:]])  # the direct twin after each tick's command
    assert emulated.shape == (len(reference), 6)
    assert np.abs(emulated[:-1] - measured).max() < EXACT_RAD
    assert np.abs(measured - measured[0]).max() > 0.3  # it really moved
    assert c.commands_seen["tooldoinstant"] == 3  # the gripper output set open, closed, opened again


def _tube_error(reference: np.ndarray, trial: np.ndarray, window: int) -> np.ndarray:
    """Per tick: distance (max over joints) from trial[k] to the nearest reference[j], |j - k| <= window."""
    errors = np.empty(len(trial))
    for k in range(len(trial)):
        nearby = reference[max(0, k - window): k + window + 1]
        errors[k] = np.abs(nearby - trial[k]).max(axis=1).min()
    return errors


def _log(directory: Path):
    (path,) = directory.glob("*/episode.mcap")
    return load_episode(path).ticks


def test_stack_run_on_the_emulator_follows_the_direct_twin(tmp_path):
    python = sys.executable
    settings = tmp_path / "relaxed.toml"
    settings.write_text(RELAXED_TOML)
    emulator, ports = start_emulator("--enable-s", "0.05")
    try:
        nova = subprocess.run([python, "-m", "stack.run", "--robot", "nova", "--host", "127.0.0.1",
                               "--dashboard-port", str(ports["dashboard"]), "--feedback-port", str(ports["feedback"]),
                               "--config", str(settings), "--log-dir", str(tmp_path / "nova")],
                              capture_output=True, text=True, timeout=120)
    finally:
        stop_emulator(emulator, timeout=10)
    assert nova.returncode == 0, nova.stdout + nova.stderr
    assert "robot nova (nova5): finished" in nova.stdout and "safety: normal" in nova.stdout, nova.stdout
    sim = subprocess.run([python, "-m", "stack.run", "--robot", "sim", "--source", "scripted", "--no-cameras",
                          "--config", str(settings), "--log-dir", str(tmp_path / "sim")],
                         capture_output=True, text=True, timeout=120)
    assert sim.returncode == 0, sim.stderr
    reference, trial = _log(tmp_path / "sim"), _log(tmp_path / "nova")
    assert len(trial) == len(reference)  # the same episode, tick for tick
    # The same plan; it starts from where each arm really is (the emulator's has settled under gravity for a while).
    np.testing.assert_allclose(trial.approved[:, :6], reference.approved[:, :6], atol=1e-3)
    q_ref, q_trial = reference.q[:, :6], trial.q[:, :6]
    tube = _tube_error(q_ref, q_trial, TUBE_TICKS)
    assert tube.max() < TUBE_RAD, f"{np.degrees(tube.max()):.3f} deg off the path at tick {tube.argmax()}"
    median = np.median(np.abs(q_trial - q_ref).max(axis=1))
    assert median < MEDIAN_RAD, f"median tick error {np.degrees(median):.4f} deg"
    assert np.abs(q_ref - q_ref[0]).max() > 0.3  # the episode moves: a frozen arm could not match
