"""`python -m stack.run --robot sim`: run one headless episode on the twin (or a real Nova) and print a summary.

On the twin the default episode is the ActMem policy (the shipped checkpoint) on the default task, R3, judged by the
task; `--source scripted` runs the scripted motion instead (the default on a Nova). On a Nova `--source policy`
runs an image-mode policy on the real cameras (`--camera NAME=URL`), on a worker thread in wall-clock time, and the
controller judges the task (the emulator's task scene; docs/realtime.md, "5. The policy on the real-arm path").
Defaults are embedded: no config file, no hardware and no network are needed for `--robot sim`. A TOML file
(`--config`) overrides the defaults and flags override the file; every bad value is reported with its field name.
Exit status: 0 when the episode ran to its end (the policy's step limit, or the script's end) whatever the task's
outcome (the summary and the log say it); 1 when it was cut short, failed or ended in a safety stop; 2 for a bad
setting; 130 on Ctrl-C.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from drivers.base import Driver
from logs.metadata import EpisodeInfo, new_log_path
from logs.recorder import Recorder
from logs.taps import RecordedChunkSource
from safety.supervisor import SafetySupervisor
from stack.config import RunConfig
from stack.description import ArmSpec, arm_spec
from stack.core import cli
from stack.core.errors import ConfigError
from stack.core.ticks import Clock
from stack.episode import EpisodeSource, SupervisedRun, chunk_execution, run_supervised
from stack.episode import ctrl_c_stops  # noqa: F401 (the Ctrl-C rule of this command; tests use it)
from stack.execution.executor import ChunkExecutor
from stack.execution.feeds import InlineChunkFeed, ThreadedChunkFeed
from stack.execution.latency import LatencyModel
from stack.execution.scripted import ScriptedChunkSource
from stack.execution.tap import ExecutedActionTap
from stack.execution.motion import demo_waypoints
from stack.run_args import build_parser, config_from_args  # noqa: F401 (the command's flags; tests use them)
from stack.summary import EpisodeResult, _safety_summary, summarize  # noqa: F401 (_safety_summary: tests)

if TYPE_CHECKING:  # the policy modules import torch: only a policy episode loads them (--robot nova starts fast)
    from stack.policy_episode import PolicyEpisode
    from stack.policy_setup import LoadedPolicy


def build_robot(config: RunConfig, arm: ArmSpec, scene: PolicyEpisode | None = None
                ) -> tuple[Driver, Clock, object]:
    """(driver, loop clock, twin or None) for config.robot (on the twin, `scene`'s task scene if given); the
    episode itself is the same for every robot."""
    if config.robot == "nova":
        from drivers.dobot import FeedbackClock, NovaDriver
        from stack.core.clock import WallClock

        driver = NovaDriver(arm, config.nova)
        if config.nova.pace == "feedback":  # each tick starts on a fresh 8 ms packet
            return driver, FeedbackClock(driver.feedback, 1.0 / config.loop.servo_rate_hz), None
        return driver, WallClock(), None
    from sim.clock import TwinClock
    from sim.twin import Twin
    from sim.twin_driver import TwinDriver

    if config.robot == "can":  # CiA 402 joints over CAN; on the virtual bus, nodes backed by this twin
        from stack.can_robot import build_can_robot

        twin = None
        if config.can.with_virtual_nodes:
            twin = scene.build_twin(arm, config.twin) if scene is not None else Twin(arm, config.twin)
        return build_can_robot(arm, config.can, config.loop.servo_rate_hz, twin)
    twin = scene.build_twin(arm, config.twin) if scene is not None else Twin(arm, config.twin)
    return TwinDriver(twin), TwinClock(twin), twin


def run_episode(config: RunConfig, policy: LoadedPolicy | None = None, live=None) -> EpisodeResult:
    """Build the robot (twin or Nova), and run the episode (the policy on its task, or the scripted motion) through
    the supervised-episode runner (stack.episode). `policy`: an already loaded policy (the evaluation reuses one).
    `live`: a started logs.live.LiveServer (--live) that sees every tick, frame and safety event."""
    from sim.cameras import TwinCameras

    arm = arm_spec(config.arm)
    scene = None
    if config.source == "policy":
        from stack.policy_episode import PolicyEpisode

        scene = PolicyEpisode(config, policy)
    if scene is not None:  # the chunk contract is the checkpoint's
        config = dataclasses.replace(config, execution=scene.execution)
    driver, clock, twin = build_robot(config, arm, scene)
    if twin is not None and config.cameras.rig:
        from stack.camera_setup import apply_rig_to_twin

        apply_rig_to_twin(twin, config.cameras.rig)  # the twin renders what the rig's calibrated cameras see
    with_cameras = config.cameras.enabled and twin is not None
    sources = config.cameras.sources if config.cameras.enabled and twin is None else ()  # real cameras (--camera)
    observers = [scene.judge] if scene is not None and scene.judge is not None else []  # a real arm: no judge
    camera_names = arm.cameras if with_cameras else tuple(c.partition("=")[0] for c in sources)
    recorder = None
    if config.log.enabled:
        task = {"task": scene.spec.name, "instruction": scene.spec.instruction} if scene else {}
        info = EpisodeInfo(config.robot, config.arm, config.loop.servo_rate_hz, **task,
                           action_rate_hz=config.execution.action_rate_hz, cameras=camera_names,
                           config_json=json.dumps(dataclasses.asdict(config), default=str))
        # The executed-action tap records each action step (below), so the recorder must not derive its own.
        log_config = dataclasses.replace(config.log, action_rate_hz=0.0, rig=config.log.rig or config.cameras.rig)
        recorder = Recorder(new_log_path(config.log.dir, config.robot), arm, info, log_config)
    real = None
    if sources:
        from stack.camera_setup import real_cameras

        real, real_frames = real_cameras(sources, config.loop.servo_rate_hz, config.cameras.rate_hz, recorder,
                                         arm.cameras)
        observers.append(real_frames)
        if scene is not None:  # an image policy on a real arm sees these cameras
            from stack.camera_setup import check_frame_sizes

            try:
                check_frame_sizes(real, scene.cameras, scene.view_size)
            except ConfigError:
                real.close()
                raise
    cameras = None
    if with_cameras:
        from sim.render import CameraRig

        rig = CameraRig(twin.model, arm.cameras, config.cameras.width, config.cameras.height)
        sinks = ((recorder.on_frames,) if recorder else ()) + ((live.on_frames,) if live is not None else ())
        cameras = TwinCameras(twin, rig, round(config.loop.servo_rate_hz / config.cameras.rate_hz), sinks)
        observers.append(cameras)
    executors = []
    if live is not None:
        observers.append(live)

    def make_source(supervisor: SafetySupervisor) -> EpisodeSource:
        if live is not None:
            live.watch_safety(supervisor)
        source = scene.make_source(real if twin is None else cameras) if scene is not None else None
        executor, tap, feed = _chunk_execution(config, arm, supervisor, recorder, policy=source,
                                               simulated=clock.simulated, scene=scene)
        executors.append(executor)
        return EpisodeSource(executor, (tap,), (tap.close, feed.close))  # the last block, cut short by the end

    def task_outcome(run: SupervisedRun) -> dict:
        task = scene.outcome(run.supervisor.state.value)
        if task is None:  # a real arm: the controller judges the task; the log says what ran and where it is judged
            return dict(task=scene.spec.name, seed=config.seed, policy=scene.policy.name,
                        step_limit=scene.step_limit, judged_by="controller")
        for t, event in scene.episode.events:
            recorder.log_event(round(t * 1e9), "info", f"task event {event}", source="task")
        return dict(success=task.success, score=f"{task.score:.4f}", seed=config.seed, policy=scene.policy.name,
                    events=" ".join(task.events))

    try:
        if recorder is not None:
            recorder.start()
        run = run_supervised(driver, arm, clock, make_source, rate_hz=config.loop.servo_rate_hz,
                             max_ticks=round(config.loop.max_duration_s * config.loop.servo_rate_hz),
                             safety=config.safety, observers=observers, recorder=recorder,
                             outcome=task_outcome if scene is not None else None, rest_at_limit=True, ctrl_c=True)
    finally:
        if cameras is not None:
            cameras.rig.close()
        if real is not None:
            real.close()
    report, supervisor = run.report, run.supervisor
    error = float(np.max(np.abs(report.final_state.q - supervisor.last_approved.q)))
    return EpisodeResult(
        report=report,
        supervisor=supervisor,
        camera_frames=cameras.frames if cameras else 0,
        camera_render_s=cameras.render_s if cameras else 0.0,
        tracking_error_rad=error,
        log=run.log,
        execution=executors[0].stats,
        task=scene.outcome(supervisor.state.value) if scene is not None else None,
        task_note=scene.describe_unjudged() if scene is not None and scene.on_real_arm else "",
        policy=scene.policy.describe() if scene is not None else "",
        source=scene.source if scene is not None else None,
    )


def _chunk_execution(config: RunConfig, arm: ArmSpec, supervisor: SafetySupervisor, recorder: Recorder | None,
                     policy=None, simulated: bool = True, scene: PolicyEpisode | None = None
                     ) -> tuple[ChunkExecutor, ExecutedActionTap, InlineChunkFeed | ThreadedChunkFeed]:
    """The chunk source (`policy`, or the scripted motion) -> ChunkExecutor, with the executed-action tap.

    The script makes a chunk in about 0.5 ms, pure Python: inline on the servo thread costs less than a worker thread
    would (which takes the GIL from the servo thread). The policy runs inline in simulated time (deterministic: a
    slow query only slows the simulation) and on a worker thread (ThreadedChunkFeed) on the wall clock, where a
    late chunk makes the arm hold, never miss a tick."""
    ex = config.execution
    source = policy if policy is not None else ScriptedChunkSource(arm, demo_waypoints(arm), ex)
    if recorder is not None:
        source = RecordedChunkSource(source, recorder, ex.action_rate_hz)  # every chunk into the log
    on_step = None
    if recorder is not None:
        def on_step(record, action, valid):
            recorder.record_executed(record.state.stamp_ns, action, round(record.t * ex.action_rate_hz), valid)
            if scene is not None and scene.episode is not None:  # the objects' poses, as demonstrations record
                recorder.record_objects(record.state.stamp_ns, scene.episode.object_state())
    latency = LatencyModel.from_config(ex, config.seed) if simulated else None  # a simulated inference delay
    if not simulated and getattr(policy, "rtc_delay_s", None) == 0.0 and ex.realtime_chunking:
        policy.rtc_delay_s = -1.0  # on the wall clock RTC plans for the measured query times
    chunks = chunk_execution(arm, ex, config.loop.servo_rate_hz, source, supervisor,
                             threaded=policy is not None and not simulated, on_step=on_step, latency=latency)
    return chunks.executor, chunks.tap, chunks.feed


@cli.command(build_parser)
def main(args: argparse.Namespace) -> int:
    config = config_from_args(args)
    if config.source == "policy":
        from stack.policy_setup import pin_policy_threads

        pin_policy_threads()
    live = None
    if args.live:
        from logs.live import LiveServer

        live = LiveServer(arm_spec(config.arm), host=args.live_host, port=args.live_port).start()
        print(f"live view: ws://{live.host}:{live.port} (Foxglove: open connection)", file=sys.stderr)
    try:
        result = run_episode(config, live=live)
    finally:
        if live is not None:
            live.stop()
    lines = summarize(config, result).splitlines()
    if result.log is not None and not result.log.error:
        lines += episode_files(result.log.path, args.video)
    print(lines[0] if args.quiet else "\n".join(lines))
    if result.report.stopped_by:
        return 130  # stopped by the operator (Ctrl-C): a clean exit, the conventional code for SIGINT
    # A stop the supervisor made (measured feedback, tracking, envelope) is a fault even if the script ran out.
    return 0 if result.report.finished and result.supervisor.state.moving_allowed else 1


def episode_files(log: Path, video: Path | None) -> list[str]:
    """What the main job writes beside its log, made from the log: the joint/safety plot, and the mp4 if asked."""
    from logs.episode import load_episode
    from logs.plot import plot_episode

    episode = load_episode(log)
    lines = [f"plot: {plot_episode(log.with_name('episode.png'), episode)}"]
    if video is not None:
        from logs.video import write_video

        lines.append(f"video: {write_video(episode, video)}")
    return lines


if __name__ == "__main__":
    raise SystemExit(main())
