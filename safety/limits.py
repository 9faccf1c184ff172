"""Per-tick joint limits: turn a proposed joint target into one the arm can follow without a jump.

Order per tick: velocity limit (speed-scaled); a braking bound towards the proposal, so a target the arm cannot
follow (a jump) is approached without overshoot; the acceleration limit; a braking bound that keeps every joint
able to stop before its position limit; and a position clamp that never moves a joint further out than it already
is. A proposal that respects the limits passes through unchanged. The position-limit bound includes the time a
jerk-limited stop needs to reverse its acceleration, so the supervisor's controlled stop (safety.stopping) from any
shaped state ends inside the limits too.
"""

from __future__ import annotations

import numpy as np

POSITION, VELOCITY, ACCELERATION = 1, 2, 4  # bits of what `MotionLimiter.shape` had to limit
GRIPPER, BRAKING = 8, 16  # the supervisor's own: gripper outside [0, 1]; braking early for a joint limit


class MotionLimiter:
    """Preallocated shaping of one target per tick. All arrays are per joint, SI units."""

    def __init__(self, q_low: np.ndarray, q_high: np.ndarray, v_max: np.ndarray, a_max: np.ndarray,
                 brake_a: np.ndarray, brake_j: np.ndarray, dt: float):
        self.q_low, self.q_high = np.array(q_low, dtype=float), np.array(q_high, dtype=float)
        self.v_max, self.a_max, self.dt = np.array(v_max, dtype=float), np.array(a_max, dtype=float), dt
        self.brake_a = np.array(brake_a, dtype=float)  # the controlled stop's deceleration and jerk
        # Braking allowance: one tick of reaction plus the jerk-limited swing of acceleration from +a to -a.
        self._jerk = np.array(brake_j, dtype=float)
        self._lead = dt + (self.a_max + self.brake_a) / self._jerk
        self._v = np.zeros_like(self.v_max)
        self._bound = np.zeros_like(self.v_max)
        self._tmp = np.zeros_like(self.v_max)
        self._lag = np.zeros_like(self.v_max)
        self._accel_down = np.zeros_like(self.v_max)

    def braking_speed(self, distance: np.ndarray, out: np.ndarray, lead: np.ndarray | float | None = None,
                      a: np.ndarray | None = None) -> np.ndarray:
        """Fastest speed towards a point `distance` away from which a stop still fits (v*lead + v^2/2a <= d)."""
        lead = self._lead if lead is None else lead
        a = self.brake_a if a is None else a
        np.maximum(distance, 0.0, out=out)
        out *= 2.0 / a
        out += np.square(lead)
        np.sqrt(out, out=out)
        out -= lead
        out *= a
        return out

    def shape(self, q_des: np.ndarray, q_prev: np.ndarray, v_prev: np.ndarray, x_prev: np.ndarray,
              speed_scale: float, out: np.ndarray) -> int:
        """Write the shaped target into `out`; return the bits (POSITION | VELOCITY | ACCELERATION) that bound.

        `q_prev`, `v_prev`: the last commanded position and velocity; `x_prev`: the last proposed position.
        """
        flags = 0
        v, bound, tmp, dt = self._v, self._bound, self._tmp, self.dt
        if (q_des < self.q_low).any() or (q_des > self.q_high).any():
            flags |= POSITION
        np.subtract(q_des, q_prev, out=v)
        v /= dt
        np.multiply(self.v_max, speed_scale, out=bound)
        if (np.abs(v) > bound).any():
            flags |= VELOCITY
            np.clip(v, -bound, bound, out=v)
        # Close the lag behind the proposal (x_prev - q_prev) no faster than a stop at the proposal allows,
        # on top of the proposal's own velocity: zero lag (a feasible proposal) leaves v as it is.
        lag = np.subtract(x_prev, q_prev, out=self._lag)
        np.abs(lag, out=tmp)
        closing = self.braking_speed(tmp, bound, dt, self.a_max)
        np.copysign(closing, lag, out=closing)
        np.subtract(q_des, x_prev, out=tmp)
        tmp /= dt  # the proposal's own velocity
        closing += tmp
        np.minimum(v, closing, out=v, where=lag > 0)
        np.maximum(v, closing, out=v, where=lag < 0)
        # Acceleration limit, tightened near the velocity limit so that the jerk-limited stop's velocity hump
        # (a^2 / 2j) stays under it: a <= j(-dt + sqrt(dt^2 + 2 (v_max - v) / j)), the braking formula again.
        np.subtract(self.v_max, v_prev, out=tmp)
        np.minimum(self.braking_speed(tmp, bound, dt, self._jerk), self.a_max, out=bound)
        np.add(self.v_max, v_prev, out=tmp)
        np.minimum(self.braking_speed(tmp, self._accel_down, dt, self._jerk), self.a_max, out=self._accel_down)
        bound *= dt
        bound += v_prev
        np.multiply(self._accel_down, -dt, out=tmp)
        tmp += v_prev
        if (v < tmp - 1e-12).any() or (v > bound + 1e-12).any():
            flags |= ACCELERATION
            np.clip(v, tmp, bound, out=v)
        np.subtract(self.q_high, q_prev, out=tmp)
        np.minimum(v, self.braking_speed(tmp, bound), out=v)
        np.subtract(q_prev, self.q_low, out=tmp)
        np.maximum(v, -self.braking_speed(tmp, bound), out=v)
        np.multiply(v, dt, out=out)
        out += q_prev
        # Never past a limit, and never a jump: a joint already outside (measured start) may only come back.
        np.clip(out, np.minimum(self.q_low, q_prev), np.maximum(self.q_high, q_prev), out=out)
        return flags


def describe_flags(flags: int, target: np.ndarray, q_low: np.ndarray, q_high: np.ndarray, braking: str = "") -> str:
    """Words for an event: which limits bound, naming the joints whose targets were out of range."""
    q_des, parts = target[: len(q_low)], []
    if flags & POSITION:
        joints = [str(i + 1) for i in np.flatnonzero((q_des < q_low) | (q_des > q_high))]
        parts.append(f"target beyond the joint limits (with margin) on joint {', '.join(joints)}")
    if flags & VELOCITY:
        parts.append("step beyond the velocity limit")
    if flags & ACCELERATION:
        parts.append("change of speed beyond the acceleration limit")
    if flags & GRIPPER:
        parts.append(f"gripper opening {target[len(q_low)]:.3f} outside [0, 1]")
    if flags & BRAKING:
        parts.append(f"braking early: the stopping path would cross the limit of {braking}")
    return "; ".join(parts) + "; limited"
