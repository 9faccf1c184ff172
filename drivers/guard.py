"""The drivers' own last check on every target, sealed or not: defence in depth behind the supervisor.

A sealed target has passed the supervisor, so these never fire in a correct stack; they are here so that a bug
upstream (or a forged seal) still cannot send a NaN or a pose beyond the arm's joint limits to a controller.
"""

from __future__ import annotations

import math

import numpy as np

from safety.approval import ApprovedTarget, check_approved
from stack.core.errors import SafetyStop
from stack.description import ArmSpec

LIMIT_TOLERANCE = 1e-6  # rad: the supervisor may put a target exactly on its (margin-reduced) limit
_BOUNDS: dict[int, tuple[ArmSpec, list[tuple[float, float]]]] = {}  # id(arm) -> (arm, per-joint bounds as floats)


def _bounds(arm: ArmSpec) -> list[tuple[float, float]]:
    found = _BOUNDS.get(id(arm))
    if found is None or found[0] is not arm:
        found = _BOUNDS[id(arm)] = (arm, list(zip((arm.q_min - LIMIT_TOLERANCE).tolist(),
                                                  (arm.q_max + LIMIT_TOLERANCE).tolist())))
    return found[1]


def check_target(target: object, arm: ArmSpec, driver: str) -> ApprovedTarget:
    """The target, if it is supervisor-approved, finite and inside `arm`'s joint limits; SafetyStop otherwise.
    A target that passes is recognised on Python floats (the same comparisons); the numpy form finds the words."""
    target = check_approved(target)
    q = target.q
    if q.shape == (arm.dof,) and 0.0 <= target.gripper <= 1.0 and 0 < target.duration < math.inf \
            and all(low <= x <= high for x, (low, high) in zip(q.tolist(), _bounds(arm))):
        return target
    if q.shape != (arm.dof,) or not np.all(np.isfinite(q)) or not math.isfinite(target.gripper):
        raise SafetyStop(f"{driver} refuses a target that is not {arm.dof} finite joints and a finite gripper: "
                         f"{np.array2string(q, precision=3)}, gripper {target.gripper}")
    outside = np.flatnonzero((q < arm.q_min - LIMIT_TOLERANCE) | (q > arm.q_max + LIMIT_TOLERANCE))
    if outside.size:
        i = int(outside[0])
        raise SafetyStop(f"{driver} refuses joint {i + 1} at {q[i]:.4f} rad: beyond its limits "
                         f"[{arm.q_min[i]:.4f}, {arm.q_max[i]:.4f}]")
    if not 0.0 <= target.gripper <= 1.0 or not math.isfinite(target.duration) or target.duration <= 0:
        raise SafetyStop(f"{driver} refuses gripper {target.gripper} (must be in [0, 1]) or duration "
                         f"{target.duration} s (must be finite and > 0)")
    return target
