"""Measured-state supervision: is the feedback believable, and does the arm follow what it was told?

The supervisor shapes and checks what it commands; this module watches what comes back, every tick with fresh
feedback (a new `seq`; stale feedback is the feedback watchdog's business). Implausible feedback - not finite,
outside the joint limits by more than a margin, a jump no real arm can make in the time since the last sample (timed
on the arm's own clock, `RobotState.device_ns`, where the driver has one), a timestamp going backwards - and a joint
that lags its command by more than the tracking bound for longer than a short window are faults: the supervisor stops.
One fault is reported per run (latched until `restart`), so a controller that keeps sending NaN gives one event, not
one per tick.

The tracking bound per joint is `tracking_margin + tracking_lag_s * v_max`: a joint moving at its full speed
behind a controller that lags `tracking_lag_s` is that far behind; docs/safety.md gives the calibration.

Each check runs on Python floats first (the same IEEE comparisons and arithmetic as the numpy form, without ~20
numpy calls on 6-vectors a tick); only a sample that fails it goes through the numpy form, which finds the words.
"""

from __future__ import annotations

import math

import numpy as np

from safety.config import MeasuredConfig
from stack.core.state import RobotState


class MeasuredMonitor:
    """Preallocated per-tick checks of one arm's feedback against its limits and the commanded position."""

    def __init__(self, q_min: np.ndarray, q_max: np.ndarray, v_max: np.ndarray, servo_period: float,
                 config: MeasuredConfig = MeasuredConfig()):
        self.config, self.period = config, servo_period
        self.q_low = np.asarray(q_min, dtype=float) - config.limit_margin
        self.q_high = np.asarray(q_max, dtype=float) + config.limit_margin
        self.v_max = np.asarray(v_max, dtype=float)
        self.bound = config.tracking_margin + config.tracking_lag_s * self.v_max  # rad per joint
        self.window_ticks = max(1, math.ceil(config.tracking_window_s / servo_period - 1e-9))
        n = len(self.v_max)
        self._shape = self.v_max.shape
        self._limits = list(zip(self.q_low.tolist(), self.q_high.tolist()))
        self._v_list, self._bound_list = self.v_max.tolist(), self.bound.tolist()
        self._prev = [0.0] * n  # _prev_q as floats
        self._over = [0] * n  # consecutive fresh samples beyond the bound, per joint
        self._error = np.zeros(n)
        self._limit = np.zeros(n)
        self._prev_q = np.zeros(n)
        self._prev_stamp: int | None = None
        self._prev_device: int | None = None
        self._prev_seq: int | None = None
        self.worst_error = np.zeros(n)  # largest |commanded - measured| seen per joint since restart (benchmarks)
        self.tripped = ""

    def restart(self, state: RobotState | None = None) -> None:
        self._over = [0] * len(self._over)
        self.worst_error[:] = 0.0
        self.tripped = ""
        self._prev_stamp = self._prev_seq = self._prev_device = None
        if state is not None and not self.implausible(state):
            self._remember(state)

    def implausible(self, state: RobotState) -> str:
        """Why this sample cannot describe a real arm ("" when it can); checks that need no history."""
        q = np.asarray(state.q, dtype=float)
        dq = np.asarray(state.dq, dtype=float)
        if q.shape == self._shape and dq.shape == self._shape \
                and all(low <= x <= high for x, (low, high) in zip(q.tolist(), self._limits)) \
                and all(map(math.isfinite, dq.tolist())):
            return ""  # inside the limits (so finite), finite velocities: what the numpy form below passes
        if q.shape != self.v_max.shape or not np.isfinite(q).all():
            return f"measured joint positions are not {len(self.v_max)} finite numbers: {_words(q)}"
        if dq.shape != self.v_max.shape or not np.isfinite(dq).all():
            return f"measured joint velocities are not {len(self.v_max)} finite numbers: {_words(dq)}"
        outside = (q < self.q_low) | (q > self.q_high)
        if outside.any():
            i = int(np.flatnonzero(outside)[0])
            return (f"measured joint {i + 1} at {q[i]:.3f} rad is beyond its limits [{self.q_low[i]:.3f}, "
                    f"{self.q_high[i]:.3f}] (limit +- safety.measured.limit_margin)")
        return ""

    def check(self, state: RobotState, commanded: np.ndarray | None) -> str:
        """One tick: a fault's words, or "". `commanded`: the last position sent (None: nothing to track)."""
        if self.tripped or state.seq == self._prev_seq:
            return ""  # latched, or no fresh sample (the feedback watchdog counts those)
        problem = self.implausible(state) or self._history(state)
        if not problem and commanded is not None:
            problem = self._tracking(state, commanded)
        if problem:
            self.tripped = problem
            return problem
        self._remember(state)
        return ""

    def _history(self, state: RobotState) -> str:
        if self._prev_stamp is None:
            return ""
        if state.stamp_ns < self._prev_stamp:
            return (f"feedback timestamp went backwards by {(self._prev_stamp - state.stamp_ns) / 1e6:.3f} ms "
                    f"(seq {self._prev_seq} -> {state.seq})")
        elapsed_ns = state.stamp_ns - self._prev_stamp
        if state.device_ns is not None and self._prev_device is not None:
            # Judged on the arm's own clock: arrival stamps of a backlog drained at once are microseconds apart
            # while the motion in them spans the controller's whole gap.
            if state.device_ns < self._prev_device:
                return (f"the arm's own clock went backwards by {(self._prev_device - state.device_ns) / 1e6:.3f} ms "
                        f"(seq {self._prev_seq} -> {state.seq}): the controller restarted or the feedback is not its own")
            elapsed_ns = state.device_ns - self._prev_device
        elapsed = max(elapsed_ns / 1e9, self.period)
        scale, slack = self.config.jump_speed_scale * elapsed, self.config.jump_slack
        if not any(abs(x - p) > v * scale + slack for x, p, v in zip(_floats(state.q), self._prev, self._v_list)):
            return ""
        np.subtract(state.q, self._prev_q, out=self._error)
        np.abs(self._error, out=self._error)
        limit = np.multiply(self.v_max, self.config.jump_speed_scale * elapsed, out=self._limit)
        limit += self.config.jump_slack
        jumped = self._error > limit
        if jumped.any():
            i = int(np.flatnonzero(jumped)[0])
            return (f"measured joint {i + 1} jumped {self._error[i]:.3f} rad in {elapsed * 1e3:.1f} ms (at most "
                    f"{limit[i]:.3f} rad is physically possible); the feedback is not believable")
        return ""

    def _tracking(self, state: RobotState, commanded: np.ndarray) -> str:
        errors = [abs(c - x) for c, x in zip(_floats(commanded), _floats(state.q))]
        np.maximum(self.worst_error, errors, out=self.worst_error)
        # consecutive ticks over the bound, 0 where it is not
        over = self._over = [k + 1 if e > b else 0 for k, e, b in zip(self._over, errors, self._bound_list)]
        lagging = [k >= self.window_ticks for k in over]
        if any(lagging):
            i = lagging.index(True)
            self._error[:] = errors
            return (f"joint {i + 1} does not follow its command: |commanded - measured| = {self._error[i]:.3f} rad "
                    f"({math.degrees(self._error[i]):.1f} deg) beyond the tracking bound {self.bound[i]:.3f} rad for "
                    f"{self._over[i] * self.period * 1e3:.0f} ms (a drive, brake or controller fault)")
        return ""

    def _remember(self, state: RobotState) -> None:
        self._prev_q[:] = state.q
        self._prev = self._prev_q.tolist()
        self._prev_stamp, self._prev_seq, self._prev_device = state.stamp_ns, state.seq, state.device_ns


def _floats(values) -> list[float]:
    return np.asarray(values, dtype=float).tolist()


def _words(values: np.ndarray) -> str:
    return np.array2string(np.asarray(values, dtype=float), precision=3)
