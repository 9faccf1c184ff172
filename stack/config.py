"""The main job's configuration: one frozen tree, from defaults, a TOML file (`--config`) and flags, in that order."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from drivers.can.config import CanConfig
from drivers.dobot.config import NovaConfig
from logs.config import LogConfig
from safety.supervisor import SafetyConfig
from sim.twin import TwinConfig
from stack.execution.config import ExecutionConfig
from stack.core import defaults
from stack.core.settings import require


@dataclass(frozen=True)
class LoopConfig:
    servo_rate_hz: float = defaults.SERVO_RATE_HZ  # 125 Hz: the Nova streams feedback every 8 ms
    max_duration_s: float = 60.0  # hard cap on an episode, whatever the source does

    def __post_init__(self):
        require(1.0 <= self.servo_rate_hz <= 1000.0, "loop.servo_rate_hz",
                f"must be in [1, 1000] Hz, got {self.servo_rate_hz}", "use 125 (the Nova's feedback rate)")
        require(0 < self.max_duration_s <= 86400, "loop.max_duration_s",  # (inf and NaN fail this too)
                f"must be in (0, 86400] s, got {self.max_duration_s}", "use e.g. 60")


@dataclass(frozen=True)
class CameraConfig:
    enabled: bool = True
    rate_hz: float = 10.0
    width: int = 160
    height: int = 120
    sources: tuple[str, ...] = ()  # real cameras, NAME=SOURCE each (--camera; drivers/cameras), with --robot nova
    rig: str = ""  # the rig calibration file (--rig; stack/description/rig.py): the twin's cameras and the logs

    def __post_init__(self):
        require(0 < self.rate_hz <= 60, "cameras.rate_hz", f"must be in (0, 60] Hz, got {self.rate_hz}", "use 10 or 30")
        require(16 <= self.width <= 1280, "cameras.width", f"must be in [16, 1280] px, got {self.width}", "use 160")
        require(16 <= self.height <= 960, "cameras.height", f"must be in [16, 960] px, got {self.height}", "use 120")


@dataclass(frozen=True)
class PolicyRunConfig:
    """What makes the chunks: the ActMem policy on a task scene (the twin's default) or the scripted motion."""

    source: Literal["auto", "policy", "scripted"] = "auto"  # auto: policy on the twin, scripted on a Nova
    task: str | None = None  # the task the policy runs (None: R3, the default task); the scripted motion has none
    checkpoint: Path | None = None  # None: the task's shipped checkpoint (policies/checkpoints/)
    base_only: bool = False  # run the checkpoint's memoryless base alone (the paper's baseline)
    step_limit: int = 0  # action steps B the episode lasts; 0: the checkpoint's (from its demos.json)
    image_size: tuple[int, int] | None = None  # an image policy's view (W, H); None: its checkpoint's image contract
    # A remote policy (python -m policies.serve, openpi's websocket protocol) instead of a local checkpoint:
    server: str = ""  # ws://HOST:PORT ("" = run the checkpoint in this process)
    server_timeout_s: float = 2.0  # no answer within this: the episode stops, the server named (stack/remote_policy.py)
    server_api_key: str = ""  # sent as `Authorization: Api-Key ...` when set

    def __post_init__(self):
        require(self.image_size is None or (len(self.image_size) == 2 and min(self.image_size) >= 16),
                "policy.image_size", f"must be [width, height] >= 16 px, got {self.image_size}",
                "leave it out (the checkpoint's image contract) or use e.g. [64, 64]")
        require(0 < self.server_timeout_s <= 60, "policy.server_timeout_s",
                f"must be in (0, 60] s, got {self.server_timeout_s}", "use 2 (a VLA answers in 50-200 ms)")
        require(not (self.server and self.checkpoint), "policy.server", "a server and a local checkpoint both given",
                "pass one: --policy-server or --checkpoint")
        require(self.step_limit >= 0, "policy.step_limit", f"must be >= 0 action steps, got {self.step_limit}",
                "use 0 (the checkpoint's B) or the task's B, e.g. 240 for R3")
        if self.source == "scripted":
            given = [name for name, v in (("task", self.task), ("checkpoint", self.checkpoint),
                                          ("base_only", self.base_only), ("step_limit", self.step_limit),
                                          ("image_size", self.image_size)) if v]
            require(not given, f"policy.{given[0] if given else 'source'}", "the scripted motion runs no task and "
                    "no checkpoint", "drop it, or use --source policy")


DEFAULT_TASK = "R3"


@dataclass(frozen=True)
class RunConfig:
    robot: Literal["sim", "nova", "can"] = "sim"  # nova: a Nova (or its emulator) over V4 TCP; can: CiA 402 joints
    arm: Literal["nova5", "nova2"] = "nova5"
    seed: int = 0
    loop: LoopConfig = field(default_factory=LoopConfig)
    twin: TwinConfig = field(default_factory=TwinConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    cameras: CameraConfig = field(default_factory=CameraConfig)
    log: LogConfig = field(default_factory=LogConfig)  # the MCAP episode log (logs/recorder.py)
    execution: ExecutionConfig = field(default_factory=ExecutionConfig)  # chunks -> servo targets (docs/execution.md)
    nova: NovaConfig = field(default_factory=NovaConfig)  # where the controller is (--robot nova; drivers/dobot)
    policy: PolicyRunConfig = field(default_factory=PolicyRunConfig)  # the chunk source (docs/default-policy.md)
    can: CanConfig = field(default_factory=CanConfig)  # the bus and joint nodes (--robot can; docs/can.md)

    @property
    def source(self) -> str:
        """"policy" or "scripted": policy.source with "auto" resolved (policy on the twin, scripted on a Nova)."""
        if self.policy.source != "auto":
            return self.policy.source
        return "policy" if self.robot == "sim" else "scripted"

    @property
    def task(self) -> str | None:
        """The task the episode runs (the policy's), None for the scripted motion."""
        return (self.policy.task or DEFAULT_TASK) if self.source == "policy" else None

    def __post_init__(self):
        require(0 <= self.seed < 2**32, "seed", f"must be in [0, 2^32 - 1], got {self.seed}",
                "use a non-negative seed such as 0 (numpy seeds are 32-bit)")
        # The policy on a Nova sees the real cameras (--camera); stack.policy_episode refuses a low-dimensional
        # checkpoint there (the controller gives no object poses) and names the cameras an image policy needs.
        delay = self.execution.inference_delay_s or self.execution.inference_delay_samples_s
        require(self.robot != "nova" or not delay, "execution.inference_delay_s", "a modelled inference delay is "
                "for the twin's simulated time; on --robot nova the policy's delay is the real one",
                "drop --inference-delay with --robot nova")
        require(self.robot != "sim" or not self.cameras.sources, "cameras.sources", "--camera opens real cameras; "
                "the twin renders its own", "drop --camera with --robot sim (--rig sets the twin's cameras)")
        if self.robot == "nova" and self.nova.servo_t_s is None:
            require(self.loop.servo_rate_hz <= 250, "loop.servo_rate_hz", f"ServoJ's t is the servo period and must "
                    f"be >= 0.004 s; {self.loop.servo_rate_hz} Hz gives {1 / self.loop.servo_rate_hz:.4f} s",
                    "use at most 250 Hz (125 Hz matches the feedback), or set nova.servo_t_s")
        require(self.execution.action_rate_hz <= self.loop.servo_rate_hz, "execution.action_rate_hz",
                f"{self.execution.action_rate_hz} Hz is faster than the servo rate {self.loop.servo_rate_hz} Hz",
                "use an action rate at most the servo rate (25 Hz: 5 ticks per action at 125 Hz)")
        steps = 1.0 / (self.loop.servo_rate_hz * self.twin.physics_dt)
        twin_paced = self.robot == "sim" or (self.robot == "can" and self.can.with_virtual_nodes)
        require(not twin_paced or abs(steps - round(steps)) < 1e-6, "loop.servo_rate_hz",
                f"the servo period must be a whole number of physics steps ({self.twin.physics_dt} s); "
                f"{self.loop.servo_rate_hz} Hz gives {steps:.3f}", "use 125, 250 or 500 Hz with physics_dt 0.002")
