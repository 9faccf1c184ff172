"""The Nova fact sheet as data: the single source the MJCF generator and `ArmSpec` read.

Numbers come from ../shared/reference/nova-kinematics.md (DOBOT's public URDFs). Joint origins are URDF
`xyz` (m) / `rpy` (rad, fixed-axis X then Y then Z); every joint turns about its local z axis.
"""

from __future__ import annotations

from dataclasses import dataclass

# Shared by both arms (MoveIt config, not a datasheet; see the fact sheet).
JOINT_LIMITS_RAD = ((-6.28, 6.28), (-3.14, 3.14), (-2.79, 2.79), (-6.28, 6.28), (-6.28, 6.28), (-6.28, 6.28))
VELOCITY_LIMIT = 2.36  # rad/s per joint
ACCELERATION_LIMIT = 4.72  # rad/s^2 per joint
# Not on the fact sheet: a jerk limit Ruckig needs. 10x the acceleration limit reaches full acceleration in
# 0.1 s, gentle enough for a cobot's harmonic drives and still fast enough to track 20 Hz action chunks.
JERK_LIMIT = 47.2  # rad/s^3 per joint


@dataclass(frozen=True)
class ArmFacts:
    name: str
    robot_type_code: int  # CRRobotType in the feedback packet
    payload_kg: float
    joint_origins: tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...]
    link_masses: tuple[float, ...]  # base, L1..L6 (kg, CAD export)
    link_radii: tuple[float, ...]  # collision capsule radius of base, L1..L6 (m, our estimate from photos)
    flange_height_zero: float  # flange z at q = 0 (m)
    reach_j2_90: float  # horizontal flange distance from the base axis along the arm with J2 = +90 deg (m)


NOVA5 = ArmFacts(
    name="nova5",
    robot_type_code=103,
    payload_kg=5.0,
    joint_origins=(
        ((0.0, 0.0, 0.240), (0.0, 0.0, 0.0)),
        ((0.0, 0.0, 0.0), (-1.5708029, 1.5358662, 3.1415927)),
        ((-0.399756, -0.013969, 0.0), (0.0, 0.0, 0.0)),
        ((-0.329799, -0.011524, 0.134999532858734), (0.0, 0.0, -1.5358662)),
        ((0.0, -0.12, 0.0), (1.5708, 0.0, 0.0)),
        ((0.0, 0.088328, 0.0), (-1.5708, 0.0, 0.0)),
    ),
    link_masses=(1.311, 1.081, 2.546, 1.407, 0.440, 0.575, 0.130),
    link_radii=(0.075, 0.065, 0.060, 0.050, 0.045, 0.045, 0.040),
    flange_height_zero=1.09,
    reach_j2_90=0.850,
)

NOVA2 = ArmFacts(
    name="nova2",
    robot_type_code=101,
    payload_kg=2.0,
    joint_origins=(
        ((0.0, 0.0, 0.2234), (0.0, 0.0, 0.0)),
        ((0.0, 0.0, 0.0), (1.5708, 1.5708, 0.0)),
        ((-0.28, 0.0, 0.0), (0.0, 0.0, 0.0)),
        ((-0.22501, 0.0, 0.1175), (0.0, 0.0, -1.5708)),
        ((0.0, -0.12, 0.0), (1.5708, 0.0, 0.0)),
        ((0.0, 0.088004, 0.0), (-1.5708, 0.0, 0.0)),
    ),
    link_masses=(0.940, 0.803, 1.578, 0.999, 0.442, 0.575, 0.124),
    link_radii=(0.065, 0.055, 0.050, 0.045, 0.040, 0.040, 0.035),
    flange_height_zero=0.848,
    reach_j2_90=0.625,
)

ARM_FACTS = {arm.name: arm for arm in (NOVA5, NOVA2)}

# The parallel gripper we mount on both arms (our design, not DOBOT's): two fingers on slide joints.
GRIPPER_MASS = 0.6  # kg
GRIPPER_BODY_LENGTH = 0.09  # m, flange to finger root
FINGER_LENGTH = 0.06  # m
FINGER_TRAVEL = 0.04  # m per finger: opening 1.0 = 8 cm between the fingers
TCP_OFFSET = GRIPPER_BODY_LENGTH + FINGER_LENGTH - 0.015  # m along flange z: between the finger pads
