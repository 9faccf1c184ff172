"""Per-tick joint limits: turn a proposed joint target into one the arm can follow without a jump.

Order per tick: velocity limit (speed-scaled); a braking bound towards the proposal, so a target the arm cannot
follow (a jump) is approached without overshoot; the acceleration limit; a braking bound that keeps every joint
able to stop before its position limit; and a position clamp that never moves a joint further out than it already
is. A proposal that respects the limits passes through unchanged. The position-limit bound includes the time a
jerk-limited stop needs to reverse its acceleration, so the supervisor's controlled stop (safety.stopping) from any
shaped state ends inside the limits too.
"""

from __future__ import annotations

import math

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
        # Per joint as Python floats for `shape` (2/a as numpy computes it, so every step rounds alike).
        self._rows = list(zip(self.q_low.tolist(), self.q_high.tolist(), self.v_max.tolist(), self.a_max.tolist(),
                              (2.0 / self._jerk).tolist(), (2.0 / self.brake_a).tolist(),
                              self._lead.tolist(), np.square(self._lead).tolist(), self.brake_a.tolist(),
                              self._jerk.tolist()))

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
        Python floats per joint: on 6 numbers numpy's per-call cost was most of the supervisor's shaping time. Each
        step is the IEEE operation numpy did (minimum/maximum return their second argument on ties, as numpy's do).
        """
        dt = self.dt
        dt2 = dt * dt
        position = velocity = acceleration = False
        steps = []
        for (low, high, v_max, a_max, two_j, two_b, lead, lead2, brake_a, jerk), qd, qp, vp, xp in zip(
                self._rows, q_des.tolist(), q_prev.tolist(), v_prev.tolist(), x_prev.tolist()):
            position = position or qd < low or qd > high
            v = (qd - qp) / dt
            bound = v_max * speed_scale
            if abs(v) > bound:
                velocity = True
                v = -bound if v < -bound else v
                v = bound if v > bound else v
            # Close the lag behind the proposal (x_prev - q_prev) no faster than the controlled stop can still end
            # at the proposal (the braking allowance of the joint-limit bound below: a stop checked from here must
            # not overshoot a proposal near the table into it), on top of the proposal's own velocity. The last
            # step, no faster than one tick of acceleration, lands on the proposal: the approach ends, not decays.
            # Zero lag (a feasible proposal) leaves v as it is.
            lag = xp - qp
            closing = (math.sqrt(abs(lag) * two_b + lead2) - lead) * brake_a
            last = abs(lag) / dt
            last = last if last < a_max * dt else a_max * dt
            closing = closing if closing > last else last
            closing = math.copysign(closing, lag) + (qd - xp) / dt
            if lag > 0:
                v = v if v < closing else closing
            elif lag < 0:
                v = v if v > closing else closing
            # Acceleration limit, tightened near the velocity limit so that the jerk-limited stop's velocity hump
            # (a^2 / 2j) stays under it: a <= j(-dt + sqrt(dt^2 + 2 (v_max - v) / j)), the braking formula again.
            up = (math.sqrt(_positive(v_max - vp) * two_j + dt2) - dt) * jerk
            up = up if up < a_max else a_max
            down = (math.sqrt(_positive(v_max + vp) * two_j + dt2) - dt) * jerk
            down = down if down < a_max else a_max
            up = up * dt + vp
            down = down * -dt + vp
            acceleration = acceleration or v < down - 1e-12 or v > up + 1e-12
            steps.append((v, down, up, qp))
        shaped = []
        for (low, high, _, _, _, two_b, lead, lead2, brake_a, _), (v, down, up, qp) in zip(self._rows, steps):
            if acceleration:  # every joint is clipped once one is beyond its bound (as the array clip did)
                v = down if v < down else v
                v = up if v > up else v
            stop = (math.sqrt(_positive(high - qp) * two_b + lead2) - lead) * brake_a
            v = v if v < stop else stop
            stop = -((math.sqrt(_positive(qp - low) * two_b + lead2) - lead) * brake_a)
            v = v if v > stop else stop
            x = v * dt + qp
            # Never past a limit, and never a jump: a joint already outside (measured start) may only come back.
            floor = low if low < qp else qp
            ceiling = high if high > qp else qp
            x = floor if x < floor else x
            shaped.append(ceiling if x > ceiling else x)
        out[:] = shaped
        return (POSITION if position else 0) | (VELOCITY if velocity else 0) | (ACCELERATION if acceleration else 0)


def _positive(x: float) -> float:
    """np.maximum(x, 0.0) (its second argument on a tie: -0.0 gives 0.0)."""
    return x if x > 0.0 else 0.0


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
