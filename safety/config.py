"""The safety envelope as configuration: frozen dataclasses, loadable from the run config's [safety] table.

Values that depend on the arm (the workspace box) default to None and are filled by `SafetyConfig.for_arm`, so one
file can say "the defaults" for a Nova 5 and a Nova 2 alike. docs/safety.md lists every field and both arms' values.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from stack.core.settings import require

# Workspace boxes (m, base frame) that TCP, wrist and elbow must stay inside. They cover the twin's table
# (x -0.30..1.00, y -0.85..0.65 around the base) cut to each arm's reach, and stop short of the straight-up pose.
ARM_WORKSPACES = {
    "nova5": {"x": (-0.30, 0.95), "y": (-0.80, 0.65), "z": (0.02, 1.30)},
    "nova2": {"x": (-0.30, 0.75), "y": (-0.70, 0.60), "z": (0.02, 1.05)},
}


def _check_interval(value: tuple[float, float] | None, field_name: str) -> None:
    if value is not None:
        require(value[0] < value[1], field_name, f"lower bound must be below the upper bound, got {list(value)}",
                "give [low, high] in metres")


@dataclass(frozen=True)
class JointLimitConfig:
    position_margin: float = 0.05  # rad kept clear of every joint limit
    acceleration_scale: float = 1.0  # fraction of the arm's acceleration limit a target may ask for

    def __post_init__(self):
        require(0 <= self.position_margin < 0.5, "safety.joints.position_margin",
                f"must be in [0, 0.5) rad, got {self.position_margin}", "use 0.05")
        require(0 < self.acceleration_scale <= 1, "safety.joints.acceleration_scale",
                f"must be in (0, 1], got {self.acceleration_scale}", "use 1.0")


@dataclass(frozen=True)
class WorkspaceConfig:
    """A box in the base frame; None takes the arm's default (ARM_WORKSPACES)."""

    x: tuple[float, float] | None = None
    y: tuple[float, float] | None = None
    z: tuple[float, float] | None = None

    def __post_init__(self):
        for name in ("x", "y", "z"):
            _check_interval(getattr(self, name), f"safety.workspace.{name}")


@dataclass(frozen=True)
class CollisionConfig:
    """Self- and table collision on the description's collision geometry."""

    self_distance: float = 0.02  # m every checked pair of arm geoms keeps apart
    table_distance: float = 0.01  # m every arm geom keeps above the table top
    table_z: float = 0.0  # m, height of the table top in the base frame (the base stands on it)
    lookahead_checks: int = 4  # rows of Proposal.lookahead checked per tick (evenly spaced, rotating)
    stop_path_checks: int = 3  # poses checked along the stopping path of every approved target
    # Lookahead rows are checked at this rate, evenly: lookahead_checks // ceil(servo rate / this) a tick, at least 1;
    # the target and its stop path every tick whatever the rate. 125 Hz: 4 a tick at the Nova's rate, 1 at 500 Hz.
    lookahead_rate_hz: float = 125.0

    def __post_init__(self):
        require(0 <= self.self_distance <= 0.2, "safety.collision.self_distance",
                f"must be in [0, 0.2] m, got {self.self_distance}", "use 0.02")
        require(0 <= self.table_distance <= 0.2, "safety.collision.table_distance",
                f"must be in [0, 0.2] m, got {self.table_distance}", "use 0.01")
        require(-2 <= self.table_z <= 2, "safety.collision.table_z", f"must be in [-2, 2] m, got {self.table_z}",
                "use 0.0 when the arm stands on the table")
        require(0 <= self.lookahead_checks <= 64, "safety.collision.lookahead_checks",
                f"must be in [0, 64], got {self.lookahead_checks}", "use 4 (see docs/safety.md for the cost)")
        require(1 <= self.lookahead_rate_hz <= 1000, "safety.collision.lookahead_rate_hz",
                f"must be in [1, 1000] Hz, got {self.lookahead_rate_hz}", "use 125 (the servo rate of a Nova)")
        require(1 <= self.stop_path_checks <= 16, "safety.collision.stop_path_checks",
                f"must be in [1, 16], got {self.stop_path_checks}", "use 3")


@dataclass(frozen=True)
class WatchdogConfig:
    feedback_timeout_s: float = 0.1  # no fresh robot state (seq) for this long -> protective stop
    # Stale proposals for this long -> protective stop. Before that the arm already decelerates and holds; the
    # latch says the policy is gone, so it is generous enough for a slow policy's late chunk.
    policy_timeout_s: float = 1.0

    def __post_init__(self):
        require(0 < self.feedback_timeout_s <= 1.0, "safety.watchdog.feedback_timeout_s",
                f"must be in (0, 1] s, got {self.feedback_timeout_s}", "use 0.1 (12 Nova feedback periods)")
        require(0 < self.policy_timeout_s <= 10.0, "safety.watchdog.policy_timeout_s",
                f"must be in (0, 10] s, got {self.policy_timeout_s}", "use 1.0")


@dataclass(frozen=True)
class StopConfig:
    deceleration_scale: float = 1.0  # fraction of the arm's acceleration and jerk limits a controlled stop uses
    ramp_in_s: float = 0.5  # after start or reset, the speed limit rises from 0 to full over this long

    def __post_init__(self):
        require(0.1 <= self.deceleration_scale <= 1, "safety.stop.deceleration_scale",
                f"must be in [0.1, 1], got {self.deceleration_scale}", "use 1.0 (the arm's full limits)")
        require(0 <= self.ramp_in_s <= 10, "safety.stop.ramp_in_s", f"must be in [0, 10] s, got {self.ramp_in_s}",
                "use 0.5")


@dataclass(frozen=True)
class TeleopGuardConfig:
    """Start-up guard for teleoperation (safety.teleop_guard); see docs/safety.md for why these values."""

    engage_threshold: float = 0.3  # rad: refuse to engage while any joint of leader and follower differs more
    ramp_rate: float = 0.5  # rad/s: the command moves from the follower's pose to the leader's no faster
    abort_gap: float = 0.5  # rad: once engaged, a leader-follower gap beyond this disengages
    gripper_ramp_rate: float = 1.0  # opening per second while ramping in (full stroke in 1 s)

    def __post_init__(self):
        require(0 < self.engage_threshold <= 0.8, "safety.teleop.engage_threshold",
                f"must be in (0, 0.8] rad, got {self.engage_threshold}", "use 0.3 (GELLO allows at most 0.8)")
        require(0 < self.ramp_rate <= 2.0, "safety.teleop.ramp_rate", f"must be in (0, 2] rad/s, got {self.ramp_rate}",
                "use 0.5")
        require(self.abort_gap > self.engage_threshold, "safety.teleop.abort_gap",
                f"must exceed engage_threshold ({self.engage_threshold} rad), got {self.abort_gap}", "use 0.5")
        require(0 < self.gripper_ramp_rate <= 10, "safety.teleop.gripper_ramp_rate",
                f"must be in (0, 10] per s, got {self.gripper_ramp_rate}", "use 1.0")


@dataclass(frozen=True)
class MeasuredConfig:
    """What feedback is believable and how closely the arm must follow (safety.measured; docs/safety.md)."""

    limit_margin: float = 0.05  # rad a measured joint may read beyond its limit (encoder noise) before a fault
    jump_speed_scale: float = 3.0  # a sample may move at most this multiple of the velocity limit since the last
    jump_slack: float = 0.01  # rad added to that (quantisation, a stamp taken on arrival)
    # The controller's lag: bound = margin + lag * v_max (0.27 rad on a Nova). The twin's servo lags up to 0.056 s
    # (J2 under gravity at 2.2 rad/s, 0.126 rad behind): twice that, so normal runs stay under half the bound.
    tracking_lag_s: float = 0.1
    tracking_margin: float = 0.03  # rad
    tracking_window_s: float = 0.1  # beyond the bound this long (fresh samples) -> protective stop

    def __post_init__(self):
        require(0 < self.limit_margin <= 0.5, "safety.measured.limit_margin",
                f"must be in (0, 0.5] rad, got {self.limit_margin}", "use 0.05")
        require(1 <= self.jump_speed_scale <= 20, "safety.measured.jump_speed_scale",
                f"must be in [1, 20], got {self.jump_speed_scale}", "use 3.0")
        require(0 <= self.jump_slack <= 0.5, "safety.measured.jump_slack",
                f"must be in [0, 0.5] rad, got {self.jump_slack}", "use 0.01")
        require(0 < self.tracking_lag_s <= 1, "safety.measured.tracking_lag_s",
                f"must be in (0, 1] s, got {self.tracking_lag_s}", "use 0.1 (calibrated, docs/safety.md)")
        require(0 <= self.tracking_margin <= 1, "safety.measured.tracking_margin",
                f"must be in [0, 1] rad, got {self.tracking_margin}", "use 0.03")
        require(0 < self.tracking_window_s <= 2, "safety.measured.tracking_window_s",
                f"must be in (0, 2] s, got {self.tracking_window_s}", "use 0.1")


@dataclass(frozen=True)
class SafetyConfig:
    speed_scale: float = 1.0  # fraction of the arm's velocity limit any target may ask for
    reduced_speed_scale: float = 0.25  # fraction used in the reduced-speed state
    reduced_speed_band: float = 0.05  # m: closer than this to the workspace boundary or a collision -> reduced speed
    joints: JointLimitConfig = field(default_factory=JointLimitConfig)
    workspace: WorkspaceConfig = field(default_factory=WorkspaceConfig)
    collision: CollisionConfig = field(default_factory=CollisionConfig)
    watchdog: WatchdogConfig = field(default_factory=WatchdogConfig)
    stop: StopConfig = field(default_factory=StopConfig)
    teleop: TeleopGuardConfig = field(default_factory=TeleopGuardConfig)
    measured: MeasuredConfig = field(default_factory=MeasuredConfig)

    def __post_init__(self):
        require(0 < self.speed_scale <= 1, "safety.speed_scale", f"must be in (0, 1], got {self.speed_scale}",
                "use 1.0 for full speed, less to slow the arm")
        require(0 < self.reduced_speed_scale <= 1, "safety.reduced_speed_scale",
                f"must be in (0, 1], got {self.reduced_speed_scale}", "use 0.25")
        require(0 <= self.reduced_speed_band <= 0.5, "safety.reduced_speed_band",
                f"must be in [0, 0.5] m, got {self.reduced_speed_band}", "use 0.05")

    def for_arm(self, arm_name: str) -> SafetyConfig:
        """This config with the arm's defaults filled in where a field was left None."""
        defaults = ARM_WORKSPACES[arm_name]
        box = {k: getattr(self.workspace, k) if getattr(self.workspace, k) is not None else v for k, v in defaults.items()}
        return dataclasses.replace(self, workspace=WorkspaceConfig(**box))
