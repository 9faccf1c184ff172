"""One expert episode on the twin, through the real path, recorded the way a teleop demonstration is.

    task reset (seeded) -> ScriptedExpert (ChunkSource) -> InlineChunkFeed -> ChunkExecutor (Ruckig)
        -> ControlLoop -> SafetySupervisor -> TwinDriver -> twin physics (simulated time)

The episode is stack.episode's supervised run. At every action step the executed-action tap reports (its `on_step`:
the one capture of executed actions, the same for runs and logs) `StepSamples` keeps the observed state, the APPROVED
target sent at that tick (the executed action), the object poses and, optionally, small camera frames; with a
`logs.recorder.Recorder` it also writes them to the episode's MCAP log.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from safety.supervisor import SafetyConfig, SafetySupervisor
from sim.clock import TwinClock
from sim.experts.expert import ScriptedExpert
from sim.experts.scripts import Script
from sim.experts.style import StyleRanges
from sim.render import CameraRig
from sim.tasks import make_task
from sim.tasks.task import TaskEpisode
from sim.twin_driver import TwinDriver
from stack.description import arm_spec
from stack.execution.config import ExecutionConfig
from stack.core import defaults
from stack.core.ticks import TickRecord
from stack.episode import EpisodeSource, chunk_execution, run_supervised
from stack.core.settings import require


@dataclass(frozen=True)
class RolloutConfig:
    arm: str = defaults.ARM
    servo_rate_hz: float = defaults.SERVO_RATE_HZ
    execution: ExecutionConfig = field(default_factory=ExecutionConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    cameras: bool = False  # render head + wrist at every action step
    image_width: int = defaults.DEMO_IMAGE_SIZE[0]  # 64x64: the policies' square images (python -m sim.demos too)
    image_height: int = defaults.DEMO_IMAGE_SIZE[1]
    max_duration_s: float = 60.0  # a cap: an expert that has not finished by then has failed
    pace: tuple[float, float] = StyleRanges().speed  # the operators' speeds (moves' durations are divided by one)

    def __post_init__(self):
        require(16 <= self.image_width <= 640, "demos.image_width", f"must be in [16, 640] px, got {self.image_width}",
                f"use {defaults.DEMO_IMAGE_SIZE[0]} (small: the arrays hold every step)")
        require(16 <= self.image_height <= 480, "demos.image_height",
                f"must be in [16, 480] px, got {self.image_height}", f"use {defaults.DEMO_IMAGE_SIZE[1]}")
        require(self.max_duration_s > 0, "demos.max_duration_s", f"must be > 0 s, got {self.max_duration_s}",
                "use 60")
        (low, high), default = self.pace, StyleRanges().speed
        require(0.3 <= low <= high <= 3.0, "demos.pace", f"must be two speeds 0.3 <= low <= high <= 3.0, got "
                f"{low:g} {high:g}", f"use {default[0]:g} {default[1]:g} (the default) or e.g. 0.7 1.2 for slower "
                "operators too")


class StepSamples:
    """The executed-action tap's `on_step`: one sample per action step (state, executed action, valid, objects,
    frames), also written to `recorder` if given."""

    def __init__(self, episode: TaskEpisode, rig: CameraRig | None = None, recorder=None):
        self.episode, self.rig, self.recorder = episode, rig, recorder
        self.state: list[np.ndarray] = []
        self.executed: list[np.ndarray] = []
        self.valid: list[bool] = []
        self.objects: list[np.ndarray] = []
        self.frames: dict[str, list[np.ndarray]] = {}
        self.ticks: list[int] = []

    def __call__(self, record: TickRecord, action: np.ndarray, valid: bool) -> None:
        state = record.state
        step, stamp = len(self.executed), state.stamp_ns
        objects = self.episode.object_state().copy()
        self.ticks.append(record.tick)
        self.state.append(np.append(state.q, state.gripper))
        self.executed.append(action)
        self.valid.append(valid)
        self.objects.append(objects)
        frames = self.rig.render(self.episode.twin.data) if self.rig is not None else {}
        for camera, image in frames.items():
            self.frames.setdefault(camera, []).append(image)
        if self.recorder is not None:
            self.recorder.record_executed(stamp, action, step, valid)
            self.recorder.record_objects(stamp, objects)
            if frames:
                self.recorder.on_frames(stamp, frames)


@dataclass
class Rollout:
    task: str
    seed: int
    instruction: str
    success: bool
    score: float
    violation: str | None
    events: list[tuple[float, str]]
    marks: list[tuple[int, str]]  # (action step, stage) of the expert's plan
    state: np.ndarray  # (T, 7)
    executed: np.ndarray  # (T, 7)
    valid: np.ndarray  # (T,)
    objects: np.ndarray  # (T, k)
    object_columns: list[str]
    images: dict[str, np.ndarray]  # camera -> (T, h, w, 3) uint8, if rendered
    fed: list[tuple[np.ndarray, np.ndarray]]  # the executed blocks the expert was fed back
    safety_events: list[str]
    duration_s: float
    wall_s: float

    @property
    def length(self) -> int:
        return len(self.executed)


def run_expert(task: str, seed: int, config: RolloutConfig = RolloutConfig(), recorder=None,
               script: Script | None = None) -> Rollout:
    """Reset `task` from `seed`, run its expert (or `script`) to the end, judge it; `recorder` (started) logs it."""
    wall = time.perf_counter()
    arm = arm_spec(config.arm)
    spec = make_task(task)
    twin = spec.build_twin(arm)
    episode = spec.reset(twin, seed)
    rig = CameraRig(twin.model, arm.cameras, config.image_width, config.image_height) if config.cameras else None
    ex = config.execution
    samples, experts = StepSamples(episode, rig, recorder), []

    def make_source(supervisor: SafetySupervisor) -> EpisodeSource:  # once the arm is enabled, as the expert plans
        experts.append(ScriptedExpert(episode, ex.action_rate_hz, ex.horizon, seed, script=script,
                                      ranges=StyleRanges(speed=config.pace)))
        chunks = chunk_execution(arm, ex, config.servo_rate_hz, experts[0], supervisor, on_step=samples)
        return chunks.episode_source(before=(episode,))  # the task updates before each step is sampled

    try:  # the recorder is the caller's (sim.demos closes it with the task's outcome)
        run = run_supervised(TwinDriver(twin), arm, TwinClock(twin), make_source, rate_hz=config.servo_rate_hz,
                             max_ticks=round(config.max_duration_s * config.servo_rate_hz), safety=config.safety,
                             recorder=recorder, close_recorder=False)
    finally:
        if rig is not None:
            rig.close()
    report, supervisor, expert = run.report, run.supervisor, experts[0]
    finished = report.finished and supervisor.state.moving_allowed
    violation = episode.tracker.violation or (None if finished else "the expert did not finish (cap or safety stop)")
    return Rollout(
        task=task, seed=seed, instruction=spec.instruction,
        success=finished and episode.success, score=episode.score, violation=violation,
        events=list(episode.events), marks=expert.marks,
        state=np.array(samples.state), executed=np.array(samples.executed), valid=np.array(samples.valid),
        objects=np.array(samples.objects), object_columns=episode.object_columns(),
        images={cam: np.stack(frames) for cam, frames in samples.frames.items()},
        fed=expert.fed, safety_events=[f"{e.tick}: {e.kind}: {e.reason}" for e in supervisor.events],
        duration_s=report.duration_s, wall_s=time.perf_counter() - wall,
    )
