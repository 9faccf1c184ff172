"""The controlled stop: decelerate along the current motion under the jerk and acceleration limits, then hold.

Ruckig's velocity interface plans from the last commanded position, velocity and acceleration to zero velocity,
time-synchronised so every joint comes to rest together (the arm keeps to its current direction of motion). The
same plan serves twice: every tick the supervisor checks the stopping path of the target it is about to approve,
and when it stops it streams exactly that path, so the stop it executes is one it has already checked.
"""

from __future__ import annotations

import numpy as np
from ruckig import ControlInterface, InputParameter, Result, Ruckig, RuckigError, Synchronization, Trajectory

from stack.core.errors import SafetyStop


class StopPlan:
    """One stopping trajectory, sampled at any time in [0, duration] (beyond it: at rest at the end)."""

    def __init__(self, dof: int, v_max: np.ndarray, a_max: np.ndarray, j_max: np.ndarray):
        self._ruckig = Ruckig(dof)
        self._input = InputParameter(dof)
        self._input.control_interface = ControlInterface.Velocity
        self._input.target_velocity = [0.0] * dof
        self._input.target_acceleration = [0.0] * dof
        # Ruckig checks the velocity limit even when only braking: give it room above the arm's limit.
        self._input.max_velocity = (2.0 * np.asarray(v_max, dtype=float)).tolist()
        self._a_max = np.asarray(a_max, dtype=float).tolist()
        self._input.max_acceleration = self._a_max
        self._input.max_jerk = np.asarray(j_max, dtype=float).tolist()
        self._trajectory = Trajectory(dof)
        self.duration = 0.0
        self.start = np.zeros(dof)
        self.end = np.zeros(dof)
        # Per-joint extremes of position along the plan. Ruckig 0.19 (velocity interface) adds a spurious 0 to them:
        # wider only towards 0, inside every arm's range, so the crossing check stays conservative (tests pin it).
        self.low = np.zeros(dof)
        self.high = np.zeros(dof)
        self._moving = False

    def plan(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> None:
        self.start[:] = q
        self._moving = bool(v.any() or a.any())
        if not self._moving:
            self.duration = 0.0
            self.end[:] = self.low[:] = self.high[:] = q
            return
        # (Python lists: Ruckig's bindings convert them several times faster than numpy arrays.)
        self._input.current_position = q.tolist()
        self._input.current_velocity = v.tolist()
        # Finite differences of a limited motion overshoot the limit by rounding; Ruckig rejects that.
        self._input.current_acceleration = [min(max(x, -m), m) for x, m in zip(a.tolist(), self._a_max)]
        result = self._calculate(Synchronization.Time)
        if result not in (Result.Working, Result.Finished):
            result = self._calculate(Synchronization.No)  # each joint stops on its own: still within the limits
        if result not in (Result.Working, Result.Finished):
            raise SafetyStop(f"no controlled stop from q={np.round(q, 3).tolist()}, v={np.round(v, 3).tolist()}, "
                             f"a={np.round(a, 3).tolist()}: Ruckig says {result}")
        self.duration = self._trajectory.duration
        self.end[:] = self._trajectory.at_time(self.duration)[0]
        extrema = self._trajectory.position_extrema
        self.low[:] = [extremum.min for extremum in extrema]  # (one copy each, not 12 numpy item writes)
        self.high[:] = [extremum.max for extremum in extrema]

    def crossing(self, low: np.ndarray, high: np.ndarray) -> str:
        """The joints whose extremes along the plan leave [low, high], in words ("" when none)."""
        outside = (self.low < low) | (self.high > high)
        return "joint " + ", ".join(str(i + 1) for i in np.flatnonzero(outside)) if outside.any() else ""

    def _calculate(self, synchronization: Synchronization) -> Result:
        self._input.synchronization = synchronization
        try:
            return self._ruckig.calculate(self._input, self._trajectory)
        except RuckigError:
            return Result.Error

    def position(self, t: float, out: np.ndarray) -> np.ndarray:
        if not self._moving or t >= self.duration:
            out[:] = self.end
        else:
            out[:] = self._trajectory.at_time(t)[0]
        return out
