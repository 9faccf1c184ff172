"""`python -m stack.run --robot sim`: run one headless episode on the twin (or a real Nova) and print a summary.

Defaults are embedded: no config file, no hardware and no network are needed for `--robot sim`. A TOML file
(`--config`) overrides the defaults and flags override the file; every bad value is reported with its field name.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import signal
import sys
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drivers.base import Driver
from logs.metadata import EpisodeInfo, new_log_path
from logs.recorder import Recorder, RecordingStats
from logs.taps import RecordedChunkSource
from safety.supervisor import SafetySupervisor
from stack.config import RunConfig
from stack.description import ARM_NAMES, ArmSpec, arm_spec
from stack.errors import ConfigError, StackError
from stack.loop import Clock, ControlLoop, LoopReport
from stack.execution.executor import ChunkExecutor
from stack.execution.feeds import InlineChunkFeed
from stack.execution.scripted import ScriptedChunkSource
from stack.execution.stats import ExecutionStats
from stack.execution.tap import ExecutedActionTap
from stack.motion import demo_waypoints
from stack.settings import from_dict, load_toml


@dataclass
class EpisodeResult:
    report: LoopReport
    supervisor: SafetySupervisor
    camera_frames: int
    camera_render_s: float
    tracking_error_rad: float  # |measured - last approved| at the end, max over joints
    log: RecordingStats | None = None  # the episode's MCAP log, unless --no-log
    execution: ExecutionStats | None = None  # the chunk executor's figures


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m stack.run",
        description="Run one episode of the Nova stack: a scripted motion (until a policy checkpoint is given) "
        "executed through the safety supervisor on the MuJoCo twin or a real arm.",
    )
    parser.add_argument("--robot", choices=["sim", "nova"], default=None,
                        help="which driver: sim = the MuJoCo twin (default); nova = a Nova controller (or its "
                        "emulator, python -m sim.nova_controller) over the V4 TCP protocol")
    parser.add_argument("--host", help="--robot nova: the controller's address (default 192.168.5.1)")
    parser.add_argument("--dashboard-port", type=int, metavar="P", help="--robot nova: dashboard port (default 29999)")
    parser.add_argument("--feedback-port", type=int, metavar="Q", help="--robot nova: feedback port (default 30004)")
    parser.add_argument("--arm", choices=ARM_NAMES, default=None, help="arm model (default nova5)")
    parser.add_argument("--config", type=Path, help="TOML file with settings (see docs/configuration.md); flags win")
    parser.add_argument("--servo-rate", type=float, metavar="HZ", help="servo loop rate (default 125 Hz)")
    parser.add_argument("--max-duration", type=float, metavar="S", help="hard cap on the episode length (default 60 s)")
    parser.add_argument("--no-cameras", action="store_true", help="do not render the head and wrist cameras")
    parser.add_argument("--camera-rate", type=float, metavar="HZ", help="camera frame rate (default 10 Hz)")
    parser.add_argument("--seed", type=int, help="random seed (default 0)")
    parser.add_argument("--log-dir", type=Path, metavar="DIR",
                        help="where episode logs go: DIR/<UTC time>_<robot>/episode.mcap (default runs)")
    parser.add_argument("--no-log", action="store_true", help="do not record the episode to an MCAP log")
    parser.add_argument("--quiet", action="store_true", help="print only the one-line result")
    return parser


def config_from_args(args: argparse.Namespace) -> RunConfig:
    """Defaults <- TOML file <- flags, validated by the config dataclasses."""
    config = load_toml(RunConfig, args.config) if args.config else RunConfig()
    top = {k: v for k, v in {"robot": args.robot, "arm": args.arm, "seed": args.seed}.items() if v is not None}
    loop = {k: v for k, v in {"servo_rate_hz": args.servo_rate, "max_duration_s": args.max_duration}.items()
            if v is not None}
    cameras = {k: v for k, v in {"rate_hz": args.camera_rate, "enabled": False if args.no_cameras else None}.items()
               if v is not None}
    data = dataclasses.asdict(config)
    data.update(top)
    data["loop"].update(loop)
    data["cameras"].update(cameras)
    data["nova"].update({k: v for k, v in {"host": args.host, "dashboard_port": args.dashboard_port,
                                           "feedback_port": args.feedback_port}.items() if v is not None})
    data["log"].update({k: v for k, v in {"dir": str(args.log_dir) if args.log_dir else None,
                                          "enabled": False if args.no_log else None}.items() if v is not None})
    return from_dict(RunConfig, data)


def build_robot(config: RunConfig, arm: ArmSpec) -> tuple[Driver, Clock, object]:
    """(driver, loop clock, twin or None) for config.robot; the episode itself is the same for every robot."""
    if config.robot == "nova":
        from drivers.dobot import FeedbackClock, NovaDriver
        from stack.clock import WallClock

        driver = NovaDriver(arm, config.nova)
        if config.nova.pace == "feedback":  # each tick starts on a fresh 8 ms packet
            return driver, FeedbackClock(driver.feedback, 1.0 / config.loop.servo_rate_hz), None
        return driver, WallClock(), None
    from sim.clock import TwinClock
    from sim.twin import Twin
    from sim.twin_driver import TwinDriver

    twin = Twin(arm, config.twin)
    return TwinDriver(twin), TwinClock(twin), twin


def run_episode(config: RunConfig) -> EpisodeResult:
    """Build the robot (twin or Nova), its supervisor, and run the scripted episode through the control loop."""
    from sim.cameras import TwinCameras

    arm = arm_spec(config.arm)
    period = 1.0 / config.loop.servo_rate_hz
    driver, clock, twin = build_robot(config, arm)
    with_cameras = config.cameras.enabled and twin is not None  # camera drivers for the real arm: not yet
    observers = []
    recorder = None
    if config.log.enabled:
        info = EpisodeInfo(config.robot, config.arm, config.loop.servo_rate_hz,
                           action_rate_hz=config.execution.action_rate_hz, cameras=arm.cameras if with_cameras else (),
                           config_json=json.dumps(dataclasses.asdict(config), default=str))
        # The executed-action tap records each action step (below), so the recorder must not derive its own.
        log_config = dataclasses.replace(config.log, action_rate_hz=0.0)
        recorder = Recorder(new_log_path(config.log.dir, config.robot), arm, info, log_config)
    cameras = None
    if with_cameras:
        from sim.render import CameraRig

        rig = CameraRig(twin.model, arm.cameras, config.cameras.width, config.cameras.height)
        sinks = (recorder.on_frames,) if recorder else ()
        cameras = TwinCameras(twin, rig, round(config.loop.servo_rate_hz / config.cameras.rate_hz), sinks)
        observers.append(cameras)
    report = None
    try:
        if recorder is not None:
            observers.append(recorder.start())
        with driver:
            driver.enable()
            supervisor = SafetySupervisor(arm, driver, period, config.safety)
            supervisor.start(driver.read_state())
            if recorder is not None:
                recorder.watch_safety(supervisor)
            executor, tap, feed = _chunk_execution(config, arm, supervisor, recorder)
            loop = ControlLoop(driver, supervisor, executor, clock, config.loop.servo_rate_hz,
                               (tap, *observers), rest_at_limit=True)
            try:
                with ctrl_c_stops(loop):
                    report = loop.run(max_ticks=round(config.loop.max_duration_s * config.loop.servo_rate_hz))
            finally:
                tap.close()  # the last block, cut short by the episode's end
                feed.close()
            driver.stop()
            driver.disable()
    finally:
        if cameras is not None:
            cameras.rig.close()
        log = None
        if recorder is not None:
            failure = sys.exc_info()[1]  # the error propagating through this finally, if any
            outcome = {"finished": report.finished, "ticks": report.ticks, "safety_state": supervisor.state.value} \
                if report else {"error": f"{type(failure).__name__}: {failure}"}
            log = recorder.close(outcome)
    error = float(np.max(np.abs(report.final_state.q - supervisor.last_approved.q)))
    return EpisodeResult(
        report=report,
        supervisor=supervisor,
        camera_frames=cameras.frames if cameras else 0,
        camera_render_s=cameras.render_s if cameras else 0.0,
        tracking_error_rad=error,
        log=log,
        execution=executor.stats,
    )


@contextlib.contextmanager
def ctrl_c_stops(loop: ControlLoop):
    """While running: the first Ctrl-C asks the loop for a protective stop and a clean end of the episode; a
    second one raises KeyboardInterrupt, which the loop turns into an e-stop."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    presses = 0

    def on_interrupt(signum, frame):
        nonlocal presses
        presses += 1
        if presses > 1:
            raise KeyboardInterrupt
        print("Ctrl-C: protective stop (press Ctrl-C again for an e-stop)", file=sys.stderr)
        loop.request_stop("Ctrl-C: protective stop")

    previous = signal.signal(signal.SIGINT, on_interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _chunk_execution(config: RunConfig, arm: ArmSpec, supervisor: SafetySupervisor, recorder: Recorder | None
                     ) -> tuple[ChunkExecutor, ExecutedActionTap, InlineChunkFeed]:
    """The scripted motion as chunks (the policy's stand-in) -> ChunkExecutor, with the executed-action tap.

    The script makes a chunk in about 0.5 ms, pure Python: inline on the servo thread costs less than a worker thread
    would (which takes the GIL from the servo thread). A policy (torch, which releases the GIL, and slow) goes
    through stack.execution.feeds.ThreadedChunkFeed instead."""
    ex = config.execution
    source = ScriptedChunkSource(arm, demo_waypoints(arm), ex)
    if recorder is not None:
        source = RecordedChunkSource(source, recorder, ex.action_rate_hz)  # every chunk into the log
    feed = InlineChunkFeed(source)
    on_step = None
    if recorder is not None:
        def on_step(record, action, valid):
            recorder.record_executed(record.state.stamp_ns, action, round(record.t * ex.action_rate_hz), valid)
    tap = ExecutedActionTap(ex.block, feed.feed_executed, stopped=lambda: not supervisor.state.moving_allowed,
                            on_step=on_step)
    return ChunkExecutor(arm, ex, config.loop.servo_rate_hz, feed, tap), tap, feed


def summarize(config: RunConfig, result: EpisodeResult) -> str:
    r = result.report
    lines = [
        f"robot {config.robot} ({config.arm}): {'finished' if r.finished else 'stopped'} after {r.duration_s:.2f} s "
        f"of robot time in {r.wall_s:.2f} s wall ({r.duration_s / max(r.wall_s, 1e-9):.1f}x real time)"
        + (f" ({r.stopped_by})" if r.stopped_by else ""),
        f"servo loop: {r.timing.describe()}",
        f"observers (recorder, twin cameras) per tick: p50 {r.observer_timing.work_p50_s * 1e3:.3f} ms, "
        f"max {r.observer_timing.work_max_s * 1e3:.3f} ms",
        _safety_summary(result.supervisor),
        f"final tracking error: {np.degrees(result.tracking_error_rad):.3f} deg",
    ]
    if result.execution is not None:
        lines.append(f"execution: {result.execution.describe()}")
    if result.camera_frames:
        fps = result.camera_frames / max(result.camera_render_s, 1e-9)
        lines.append(f"cameras: {result.camera_frames} frames rendered ({fps:.0f} frames/s while rendering)")
    if result.log is not None:
        problem = f"; LOG ERROR: {result.log.error}" if result.log.error else ""
        lines.append(f"log: {result.log.path} ({result.log.total} messages, {result.log.dropped} dropped{problem})")
    return "\n".join(lines)


def _safety_summary(supervisor: SafetySupervisor, shown: int = 10) -> str:
    """The final state, then every state transition with its reason (interventions without one are counted)."""
    events = supervisor.events
    transitions = [e for e in events if e.from_state != e.to_state or e.kind in ("reset", "estop")]
    others = len(events) - len(transitions)
    lines = [f"safety: {supervisor.state.value}, {len(transitions)} transitions, {others} other events"]
    lines += [f"  {e.describe()}" for e in transitions[:shown]]
    if len(transitions) > shown:
        lines.append(f"  ... {len(transitions) - shown} more in the log")
    if others:
        first = next(e for e in events if e not in transitions)
        lines.append(f"  first other event: {first.describe()}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        config = config_from_args(args)
        result = run_episode(config)
    except ConfigError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except StackError as err:
        print(f"error: {type(err).__name__}: {err}", file=sys.stderr)
        return 1
    text = summarize(config, result)
    print(text.splitlines()[0] if args.quiet else text)
    if result.report.stopped_by:
        return 130  # stopped by the operator (Ctrl-C): a clean exit, the conventional code for SIGINT
    return 0 if result.report.finished else 1


if __name__ == "__main__":
    raise SystemExit(main())
