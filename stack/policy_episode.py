"""The policy's part of an episode on the twin: the task scene, its judge over the first B action steps, the policy
chunk source, and the outcome the summary and the evaluation report. On a real arm (`--robot nova`) the same
policy runs on the real cameras' frames and no judge runs here: the controller judges (the emulator's task scene).

The judge is the task's own (sim.tasks.TaskEpisode: physics events, the strict subgoal tracker: the right count,
then the terminal action, nothing watched after it). It watches the episode's first B action steps, the paper's
task-specific step limit; the policy is asked for no chunk at or past step B, and the tail of the last chunk (at
most H - s actions, while the arm comes to rest) is not judged. Success also needs the supervisor never to have
stopped the arm (stops latch until an acknowledged reset, so the final state tells).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from safety.events import SafetyState
from stack.config import RunConfig
from stack.core.errors import ConfigError
from stack.description import ArmSpec, arm_spec
from stack.execution.config import ExecutionConfig
from stack.policy_setup import LoadedPolicy, check_arm, check_instruction, load_policy
from stack.policy_source import PolicyChunkSource, execution_for

# What the summary and the log say on a real arm, where this process cannot see the task's objects.
JUDGED_BY_CONTROLLER = ("not judged here: the outcome is the controller's judge's (the emulator's task scene, "
                        "`python -m sim.nova_controller --task T --seed S --stats-json FILE`: its \"task\" entry)")


@dataclass(frozen=True)
class TaskOutcome:
    task: str
    seed: int
    policy: str  # "ActMem" or "base (memoryless)"
    success: bool  # the tracker done at step B, and no safety stop
    score: float  # tiered: subgoals met (before any violation) / total
    matched: int
    total: int
    violation: str | None
    safety_state: str
    events: tuple[str, ...]  # the watched events, in order
    step_limit: int

    def describe(self) -> str:
        if self.success:
            state = "success"
        elif self.violation:
            state = f"failed ({self.violation})"
        elif not SafetyState(self.safety_state).moving_allowed:
            state = f"failed (safety {self.safety_state})"
        else:
            state = f"failed (incomplete after {self.step_limit} steps)"
        return (f"task {self.task} seed {self.seed} ({self.policy}): {state}, score {self.matched}/{self.total}, "
                f"events {list(self.events)}")


def image_view(policy: LoadedPolicy, arm: ArmSpec, size: tuple[int, int] | None
               ) -> tuple[tuple[str, ...], int, int, int] | None:
    """(cameras, width, height, JPEG quality) an image policy's frames are made with: its checkpoint's image
    contract (its demonstrations': size, cameras, field of view, a fresh frame every query, the logs' JPEG), which
    the run's cameras must match; `size` (policy.image_size) may only restate it. None: a low-dim policy, or an
    image checkpoint without a contract (it sees the recording cameras' latest frames, as before)."""
    if policy.obs_mode != "images":
        return None
    contract = policy.meta.get("image_contract")
    if not contract:
        if size is None:
            return None
        return tuple(arm.cameras), int(size[0]), int(size[1]), 0
    recorded = (int(contract["width"]), int(contract["height"]))
    if size is not None and tuple(size) != recorded:
        raise ConfigError("policy.image_size", f"{size[0]}x{size[1]} differs from {policy.path}'s image contract "
                          f"{recorded[0]}x{recorded[1]} (the size its demonstrations were rendered at)",
                          "drop --image-size (the contract's size is used), or retrain on frames of that size")
    cameras = tuple(contract.get("cameras", ()))
    missing = [c for c in cameras if c not in arm.cameras]
    if missing:
        raise ConfigError("cameras", f"{policy.path}'s image contract has cameras {list(cameras)}, the run's arm "
                          f"{arm.name} has {list(arm.cameras)}",
                          "run the arm the demonstrations were recorded on")
    for cam, fovy in (contract.get("fovy_deg") or {}).items():
        have = math.degrees(arm.camera_fovy(cam))
        if abs(have - float(fovy)) > 1e-3:
            raise ConfigError("cameras", f"{policy.path}'s image contract has the {cam} camera at fovy {fovy:g} deg, "
                              f"the run's {cam} camera has {have:g} deg", "retrain on demonstrations recorded with "
                              "the current cameras (python -m sim.demos), or restore the MJCF's field of view")
    return cameras, recorded[0], recorded[1], int(contract.get("jpeg_quality", 0))


def real_arm_cameras(policy: LoadedPolicy, view, config: RunConfig) -> tuple[str, ...]:
    """The cameras an image policy needs on a real arm, checked against the `--camera` sources given; a
    low-dimensional policy is refused (the controller gives no object poses)."""
    remote = getattr(policy.runner, "url", None)  # a policy server (stack/remote_policy.py)
    if policy.obs_mode != "images":
        raise ConfigError("policy.server" if remote else "policy.checkpoint", f"{remote or policy.path} is a "
                          "low-dimensional policy (robot state + object poses); on --robot "
                          f"{config.robot} the controller gives no object poses",
                          "pass an image-mode checkpoint (python -m policies.train --obs-mode images) or a "
                          "--policy-server serving one, with its cameras (--camera head=URL --camera wrist=URL)")
    from policies.config import CAMERAS

    needed = tuple(view[0]) if view is not None else tuple(policy.meta.get("cameras") or CAMERAS)
    given = tuple(c.partition("=")[0] for c in config.cameras.sources) if config.cameras.enabled else ()
    missing = [name for name in needed if name not in given]
    if missing:
        off = " (--no-cameras turns them off)" if config.cameras.sources and not config.cameras.enabled else ""
        flags = " ".join(f"--camera {name}=URL" for name in missing)
        raise ConfigError("--camera", f"the image policy {remote or policy.path} needs the cameras "
                          f"{list(needed)}; missing {missing}{off}", f"pass {flags} (a device index, /dev/video "
                          f"path or stream URL, e.g. http://127.0.0.1:8080/{missing[0]}.mjpg)")
    return needed


class StepLimitedJudge:
    """TickObserver: forwards ticks to the task's judge while fewer than `step_limit` action steps have passed."""

    def __init__(self, judge, step_limit: int, action_rate_hz: float):
        self.judge, self.until_s = judge, step_limit / action_rate_hz

    def on_tick(self, record) -> None:
        if record.t < self.until_s - 1e-9:
            self.judge.on_tick(record)


class PolicyEpisode:
    """Set-up of one policy episode: load (or take) the policy, derive the execution settings, build the scene."""

    def __init__(self, config: RunConfig, policy: LoadedPolicy | None = None):
        from sim.tasks import make_task

        self.spec = make_task(config.task)
        if policy is None and config.policy.server:  # a remote policy server (stack/remote_policy.py)
            from stack.remote_policy import connect_remote

            policy = connect_remote(config.policy.server, config.task, config.policy.server_timeout_s,
                                    config.policy.server_api_key or None)
        self.policy = policy or load_policy(config.policy.checkpoint, config.task, base_only=config.policy.base_only,
                                            seed=config.seed)
        check_instruction(self.policy, self.spec.instruction)
        check_arm(self.policy, config.arm)
        self.execution: ExecutionConfig = execution_for(self.policy.runner, config.execution)
        self.step_limit = self.policy.step_limit(config.policy.step_limit)
        self.image_view = image_view(self.policy, arm_spec(config.arm), config.policy.image_size)
        self.seed = config.seed
        # The real-arm path: frames from the real cameras, no twin and no judge in this process.
        self.on_real_arm = config.robot == "nova"
        self.cameras = real_arm_cameras(self.policy, self.image_view, config) if self.on_real_arm else ()
        # A camera that goes stale: the worker waits this long for a fresh frame, past the policy watchdog (which
        # stops the arm first, named), then the CameraStale ends the episode naming the camera.
        self.camera_wait_s = config.safety.watchdog.policy_timeout_s + 1.0
        self.episode = None
        self.judge = None
        self.source: PolicyChunkSource | None = None

    def build_twin(self, arm: ArmSpec, twin_config):
        """The task's scene, reset from the seed (objects placed, physics settled, time zero)."""
        twin = self.spec.build_twin(arm, twin_config)
        self.episode = self.spec.reset(twin, self.seed)
        self.judge = StepLimitedJudge(self.episode, self.step_limit, self.execution.action_rate_hz)
        return twin

    @property
    def view_size(self) -> tuple[int, int] | None:
        """(W, H) the policy's frames are made at (its image contract's), None: as the cameras deliver them."""
        return None if self.image_view is None else self.image_view[1:3]

    def make_source(self, cameras=None) -> PolicyChunkSource:
        """`cameras`: the twin's TwinCameras, or on a real arm the started drivers.cameras.CameraSet."""
        if self.on_real_arm:
            from stack.camera_setup import CameraObservations

            observe = CameraObservations(cameras, self.cameras, self.view_size, self.camera_wait_s)
        else:
            from sim.observations import ImageView, TwinObservations

            view = None if self.image_view is None else ImageView(*self.image_view)
            observe = TwinObservations(self.policy.obs_mode, self.episode, cameras, view)
        self.source = PolicyChunkSource(self.policy.runner, self.spec.instruction, observe, self.execution,
                                        self.step_limit, seed=self.seed)
        return self.source

    def describe_unjudged(self) -> str:
        """The summary's task line on a real arm."""
        return f"task {self.spec.name} seed {self.seed} ({self.policy.name}), B = {self.step_limit} action " \
               f"steps: {JUDGED_BY_CONTROLLER}"

    def outcome(self, safety_state: str) -> TaskOutcome | None:
        """The task judge's verdict; None on a real arm (the controller judges)."""
        if self.episode is None:
            return None
        tracker = self.episode.tracker
        safe = SafetyState(safety_state).moving_allowed
        return TaskOutcome(
            task=self.spec.name, seed=self.seed, policy=self.policy.name, success=tracker.done and safe,
            score=tracker.score, matched=tracker.matched, total=tracker.total, violation=tracker.violation,
            safety_state=safety_state, events=tuple(e for _, e in tracker.history), step_limit=self.step_limit,
        )
