"""The policy on the real-arm path: `stack.run --robot nova --source policy --camera ...` runs an image-mode checkpoint
on the wall clock (a worker thread, RTC on) against an emulator built on R3's scene, seeing the emulator's MJPEG
camera streams; the emulator's own judge watches what its twin did. Refused: a low-dimensional checkpoint (the
controller gives no object poses), missing cameras, frames of another aspect ratio. A camera that dies mid-episode
holds the arm, the policy watchdog stops it, and the run ends naming the camera."""

import re
import threading
import time

import numpy as np
import pytest
import torch

from logs.episode import load_episode
from policies import PolicyRunner
from policies.base.model import FlowVLA
from policies.checkpoint import save_checkpoint
from policies.config import base_preset, plugin_preset
from policies.plugin.actmem import ActMem
from policies.transforms import Normalization, NormStats
from sim.nova_controller import ControllerConfig, NovaController
from sim.nova_controller.camera_server import CameraServer, TwinFrames
from sim.nova_controller.task_scene import TaskJudge
from stack.description import arm_spec
from stack.run import build_parser, config_from_args, main, run_episode

from tests import loaded_machine
from tests.torch_helpers import one_torch_thread, randomize  # noqa: F401 (autouse: one torch thread per test)

LOOPBACK = "127.0.0.1"
R3_INSTRUCTION = "press the button three times, then move the arm aside"
SEED = 1000


def image_checkpoint(folder, name="images.pt", step_limit=20, spread=0.02, size=32):
    """A toy image-mode ActMem for R3 (H = 20, s = 10, 25 Hz; model input 16 px) with a size x size head + wrist
    image contract; its chunks stay within a degree or two of home (spread), randomised so every path matters."""
    torch.manual_seed(0)
    base = randomize(FlowVLA(base_preset("toy", horizon=20, exec_steps=10, action_rate_hz=25.0, object_dim=0,
                                         obs_mode="images", image_size=16, image_patch=4, max_text_tokens=16)),
                     seed=1).eval()
    home = np.append(arm_spec("nova5").home, 1.0).astype(np.float32)
    s = np.full(7, spread, np.float32)
    actmem = randomize(ActMem(base, plugin_preset("toy")), seed=2).eval()
    path = folder / name
    contract = {"cameras": ["head", "wrist"], "width": size, "height": size, "jpeg_quality": 95}
    save_checkpoint(path, base, Normalization(NormStats(home, s), NormStats(home, s), None), actmem,
                    meta={"task": "R3", "instruction": R3_INSTRUCTION, "step_limit": step_limit, "arm": "nova5",
                          "image_contract": contract})
    return path


@pytest.fixture
def r3_emulator():
    """(controller, camera server, judge): the emulator on R3's scene at SEED, streaming 32x32 head + wrist."""
    judge = TaskJudge(arm_spec("nova5"), "R3", seed=SEED)
    controller = NovaController(ControllerConfig(dashboard_port=0, feedback_port=0, enable_s=0.05, power_on_s=0.2),
                                judge.twin)
    judge.attach(controller)
    with controller:
        # small, slow streams: emulator, renderer, policy and stack share one interpreter on 2 cores here
        server = CameraServer(TwinFrames(controller.arm.twin, controller.lock, ("head", "wrist"), 32, 32, 10.0),
                              LOOPBACK, 0).start()
        try:
            yield controller, server, judge
        finally:
            server.stop()


def nova_args(tmp_path, controller, server, checkpoint, *extra, watchdog_s=3.0):
    # A loaded machine can starve the in-process emulator; and 3 s for a chunk (default 1 s): on CI (21 Dec), and in
    # 1 run of 6 with two CPU hogs here, the first chunk waited past 1 s for the starved renderer's frames. The
    # tests of the watchdog itself pass their own.
    config = tmp_path / "nova.toml"
    config.write_text(loaded_machine.NOVA_TOML +
                      f"[safety.watchdog]\nfeedback_timeout_s = 0.5\npolicy_timeout_s = {watchdog_s}\n")
    return ["--robot", "nova", "--source", "policy", "--task", "R3", "--seed", str(SEED), "--checkpoint",
            str(checkpoint), "--host", LOOPBACK, "--dashboard-port", str(controller.dashboard_port),
            "--feedback-port", str(controller.feedback_port), "--config", str(config), "--log-dir",
            str(tmp_path / "logs"), "--camera", f"head={server.url(LOOPBACK, 'head')}",
            "--camera", f"wrist={server.url(LOOPBACK, 'wrist')}", *extra]


def test_an_image_policy_drives_the_nova_from_the_emulators_cameras(tmp_path, r3_emulator, monkeypatch):
    controller, server, judge = r3_emulator
    start_q = judge.twin.data.qpos[:6].copy()
    guided, act = [], PolicyRunner.act

    def recording_act(self, obs, realtime=None):
        guided.append((realtime, {name: image.shape for name, image in obs.images.items()}))
        return act(self, obs, realtime)

    monkeypatch.setattr(PolicyRunner, "act", recording_act)
    args = nova_args(tmp_path, controller, server, image_checkpoint(tmp_path, step_limit=30), "--rtc")
    result = run_episode(config_from_args(build_parser().parse_args(args)))
    assert result.report.finished and result.supervisor.state.moving_allowed, result.supervisor.events
    assert result.task is None and "controller's judge" in result.task_note  # judged there, not here
    source = result.source
    # B = 30 steps, s = 10: queries at steps 0, 10, 20 (fewer if a loaded machine makes the first one very late),
    # and the request at step 30 (or later) refused: the step limit ended the episode, as on the twin
    assert 2 <= source.chunks == len(source.fed) <= 3 and round(source.end_t * 25) >= 30
    # the policy saw both cameras' frames, at the contract's size, and planned RTC from measured query times
    assert [shape for _, shape in guided] == [{"head": (32, 32, 3), "wrist": (32, 32, 3)}] * source.chunks
    assert guided[0][0] is None and all(rt is not None and rt.delay >= 1 for rt, _ in guided[1:])
    assert source.rtc_delay_s < 0 and guided[1][0].shift == round(25 * (source.query_t[1] - source.query_t[0]))
    episode = load_episode(result.log.path)
    assert episode.task == "R3" and episode.info("robot") == "nova"
    outcome = episode.outcome
    assert (outcome["seed"], outcome["policy"], outcome["judged_by"]) == (str(SEED), "ActMem", "controller")
    # the executed blocks fed to the memory are the approved targets at the action steps, as the log records them:
    # each block's valid rows a run of consecutive logged steps, in order (on the wall clock the first block is short
    # while the arm holds for the first chunk, and a block a late chunk overfills keeps its most recent s steps)
    steps, ticks = episode.steps, episode.ticks
    for stamp, row in zip(steps.stamp_ns, steps.executed):  # each executed row is that tick's approved target
        assert any(np.array_equal(row, approved) for approved in ticks.approved[ticks.stamp_ns == stamp])
    logged, at = steps.executed[steps.valid], 0
    for block, mask in source.fed:
        rows = block[mask]
        runs = [i for i in range(at, len(logged) - len(rows) + 1) if np.array_equal(logged[i:i + len(rows)], rows)]
        assert runs, f"a fed block is not a run of the logged steps after step {at}"
        at = runs[0] + len(rows)
    assert not source.fed[0][1].all() and sum(mask.sum() for _, mask in source.fed) >= 10
    # the chunks drove the arm: the approved targets follow the policy away from the start, the measured joints
    # followed them (the emulator's twin, which its judge watched, is where the stack measured it)
    moved = np.abs(ticks.approved[:, :6] - ticks.approved[0, :6]).max()
    assert moved > np.radians(0.3), moved
    # within 0.2 s of the targets: a loaded machine starves the in-process emulator (as in test_nova_trajectory.py)
    lag = np.abs(ticks.q[-1, :6] - ticks.approved[-25:, :6]).max(axis=1).min()
    assert lag < np.radians(0.5), np.degrees(lag)
    np.testing.assert_allclose(judge.twin.data.qpos[:6], ticks.q[-1, :6], atol=np.radians(0.5))
    assert np.abs(judge.twin.data.qpos[:6] - start_q).max() > np.radians(0.2)
    stats = judge.stats()
    assert (stats["name"], stats["seed"]) == ("R3", SEED) and {"success", "score", "events"} <= set(stats)
    assert stats["success"] is False and stats["score"] == 0.0  # an untrained toy presses nothing


def test_the_summary_names_the_controllers_judge_and_the_exit_is_clean(tmp_path, r3_emulator, capsys):
    controller, server, _ = r3_emulator
    assert main(nova_args(tmp_path, controller, server, image_checkpoint(tmp_path), "--no-log")) == 0
    out = capsys.readouterr().out
    assert "policy: ActMem from" in out and "(images, H=20, s=10 at 25 Hz)" in out
    assert f"task R3 seed {SEED} (ActMem), B = 20 action steps: not judged here" in out
    assert "on a worker thread" in out and re.search(r"policy.s camera frames: [123] observations, age p50", out)


def test_a_camera_that_dies_holds_the_arm_and_the_watchdog_stops_it_named(tmp_path, r3_emulator, capsys):
    controller, server, _ = r3_emulator
    stop = threading.Event()

    def kill_when_streaming():  # once the stack has streamed 0.5 s of ServoJ, the wrist camera dies
        while not stop.is_set() and controller.commands_seen.get("servoj", 0) < 60:
            time.sleep(0.01)
        server.kill("wrist")

    killer = threading.Thread(target=kill_when_streaming, daemon=True)
    killer.start()
    try:
        code = main(nova_args(tmp_path, controller, server, image_checkpoint(tmp_path, step_limit=250), "--quiet",
                              watchdog_s=0.5))
    finally:
        stop.set()
        killer.join(2.0)
    err = capsys.readouterr().err
    assert code == 1 and "camera wrist" in err, err
    episode = load_episode(next((tmp_path / "logs").glob("*_nova/episode.mcap")))
    assert "camera wrist" in episode.outcome["error"]
    stale = [stamp for stamp, _, source, text in episode.events if source == "cameras" and "wrist" in text]
    stops = [(stamp, text) for stamp, _, source, text in episode.events if "protective_stop (normal" in text]
    # the camera went stale, then the policy watchdog stopped the arm (named), and the arm stayed stopped
    assert stale and stops and stops[0][0] > stale[0] and "policy stale" in stops[0][1], episode.events
    assert episode.ticks.safety[-1] == "protective_stop"


def test_a_policy_server_serving_an_image_policy_drives_the_nova(tmp_path, r3_emulator, monkeypatch, capsys):
    from policies.serve import PolicyServer

    from stack.camera_setup import CameraObservations

    controller, server, _ = r3_emulator
    seen = []  # the frames the stack sends the server: made by the contract the server's metadata passes on
    observe = CameraObservations.__call__
    monkeypatch.setattr(CameraObservations, "__call__",
                        lambda self, state: seen.append(observe(self, state)) or seen[-1])
    served = PolicyServer(str(image_checkpoint(tmp_path, size=16)), LOOPBACK, 0).start()  # the streams are 32x32
    try:
        assert served.metadata["image_contract"]["width"] == 16
        args = nova_args(tmp_path, controller, server, "unused", "--no-log")
        args[args.index("--checkpoint"):args.index("--checkpoint") + 2] = ["--policy-server",
                                                                           f"ws://{LOOPBACK}:{served.port}"]
        code = main(args)
    finally:
        served.stop()
    out = capsys.readouterr()
    assert code == 0, out.err
    assert seen and all(view.images[cam].shape == (16, 16, 3) for view in seen for cam in ("head", "wrist"))
    assert f"policy: ActMem (remote) at ws://{LOOPBACK}:{served.port} (images" in out.out
    assert "not judged here: the outcome is the controller's judge's" in out.out


def test_a_stalled_policy_holds_the_arm_and_the_watchdog_stops_it_named(tmp_path, r3_emulator, monkeypatch, capsys):
    controller, server, _ = r3_emulator
    act, calls = PolicyRunner.act, []

    def stalling_act(self, obs, realtime=None):
        calls.append(time.monotonic())
        if len(calls) == 2:
            time.sleep(1.5)  # past the chunk still running (0.4 s) and the 0.5 s watchdog
        return act(self, obs, realtime)

    monkeypatch.setattr(PolicyRunner, "act", stalling_act)
    code = main(nova_args(tmp_path, controller, server, image_checkpoint(tmp_path, step_limit=40), "--no-log",
                          watchdog_s=0.5))
    out = capsys.readouterr().out
    assert code == 1 and len(calls) >= 2, out  # the episode ran to its end, but the arm was stopped: a fault
    assert "safety: protective_stop" in out and "protective_stop (normal -> protective_stop): policy stale" in out
    first = out.splitlines()[0]  # all that --quiet prints: it must say why a run that "finished" exits 1
    assert "finished after" in first and "; the supervisor stopped the arm: tick " in first and "policy stale" in first


def test_the_policy_on_a_nova_is_refused_without_what_it_needs(tmp_path, capsys):
    from tests.realtime.helpers import toy_checkpoint as lowdim_checkpoint

    images = image_checkpoint(tmp_path)
    nova = ["--robot", "nova", "--source", "policy", "--no-log"]
    assert main([*nova, "--checkpoint", str(lowdim_checkpoint(tmp_path)), "--camera", "head=0"]) == 2
    err = capsys.readouterr().err
    assert "policy.checkpoint" in err and "no object poses" in err and "--obs-mode images" in err
    assert main([*nova, "--checkpoint", str(images), "--camera", "head=http://127.0.0.1:9/head.mjpg"]) == 2
    err = capsys.readouterr().err
    assert "--camera" in err and "['head', 'wrist']" in err and "missing ['wrist']" in err and "wrist=URL" in err
    assert main([*nova, "--checkpoint", str(images)]) == 2
    assert "missing ['head', 'wrist']" in capsys.readouterr().err
    assert main([*nova, "--checkpoint", str(images), "--inference-delay", "80"]) == 2
    assert "execution.inference_delay_s" in capsys.readouterr().err


def test_frames_of_another_aspect_ratio_are_refused_before_the_arm_moves(tmp_path, r3_emulator, capsys):
    controller, _, _ = r3_emulator
    wide = CameraServer(TwinFrames(controller.arm.twin, controller.lock, ("head", "wrist"), 48, 32, 5.0), LOOPBACK,
                        0).start()
    try:
        assert main(nova_args(tmp_path, controller, wide, image_checkpoint(tmp_path), "--no-log")) == 2
    finally:
        wide.stop()
    err = capsys.readouterr().err
    assert "--camera" in err and "48x32 frames" in err and "--cameras-size 32x32" in err
    assert controller.commands_seen.get("enablerobot", 0) == 0  # refused before the arm was connected


@pytest.mark.slow
def test_the_measurement_command_reads_the_emulators_judge_and_runs_the_twin(tmp_path, capsys):
    """benchmarks/eval_nova_policy.py at toy size: one seed, the emulator its own process (its --stats-json judge)."""
    import importlib.util
    import json
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "benchmarks" / "eval_nova_policy.py"
    spec = importlib.util.spec_from_file_location("eval_nova_policy", script)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    out = tmp_path / "rows.json"
    assert bench.main(["--checkpoint", str(image_checkpoint(tmp_path, step_limit=10)), "--seeds", str(SEED), "--json",
                       str(out), "--keep", str(tmp_path / "runs"), "--cameras-fps", "10"]) == 0
    (row,) = json.loads(out.read_text())
    assert row["seed"] == SEED and row["nova"]["finished"] and row["nova"]["queries"] >= 1
    assert (row["emulator"]["name"], row["emulator"]["seed"]) == ("R3", SEED)  # the emulator process's own judge
    assert {"success", "score", "events"} <= set(row["emulator"]) and {"success", "score"} <= set(row["twin"])
    assert "streams 32x32" in capsys.readouterr().out  # the emulator streamed the image contract's size
