"""The motion a target commits the arm to, checked against the envelope: the target itself, poses along its
stopping path, and a subsample of the source's planned lookahead.

Lookahead subsampling: with n rows and K checks per tick, every row when n <= K; else every s-th row (s = ceil(n/K)
made odd) from `tick mod s`, plus the last row. A plan that shifts one row per tick then has each planned pose
checked once every s ticks (row r at tick k is time k + r + 1, and r = k mod s makes that 2k mod s, which covers
every residue when s is odd); a plan that stands still is covered in s ticks too.

Decimation: above `lookahead_rate_hz` (fast servo loops, CAN's 500 Hz) the rows are checked at that rate, not the
servo rate, and evenly: with m = ceil(servo rate / lookahead rate) the K rows of a lookahead tick become K' =
max(1, K // m) rows on every tick (1 at 500 Hz), the last row once per cycle of m ticks. Ticks then cost the same
(all K rows on every m-th tick made those ticks the loop's p99 at 500 Hz), and the argument above holds with K': s =
ceil(n / K') made odd, or n - 1 when that would pass n (a pose is n ticks in the horizon), so every planned pose is
still checked while it is ahead. Fewer than one row a tick could not do that for a plan that advances a row a tick,
hence the floor of 1 (above K x lookahead rate, at 1 kHz, that is more than the rate). The target and its stopping
path, which carry the supervisor's invariant, are checked on every tick. A pose found near the boundary stays in
force until a whole cycle of m ticks has found none, so reduced speed does not flicker.
"""

from __future__ import annotations

import math

import numpy as np

from safety.config import CollisionConfig
from safety.envelope import BREACH, NEAR, Envelope
from safety.stopping import StopPlan


class MotionAhead:
    """Per tick: `check` says whether any pose breaches the envelope; `near` whether one came near its boundary."""

    def __init__(self, envelope: Envelope, q_low: np.ndarray, q_high: np.ndarray, config: CollisionConfig,
                 servo_period: float | None = None):
        self.envelope, self.q_low, self.q_high, self.config = envelope, q_low, q_high, config
        rate = 1.0 / servo_period if servo_period else config.lookahead_rate_hz
        self.every = max(1, math.ceil(rate / config.lookahead_rate_hz - 1e-9))  # m: servo ticks per lookahead cycle
        self.per_tick = max(1, config.lookahead_checks // self.every)  # K': rows a tick
        self._ahead_near = self._cycle_near = False  # a lookahead pose was near: in the last whole cycle, in this one
        self._pose_near = False  # the last pose checked was near
        self.dof = len(q_low)
        self._pose = np.zeros(self.dof)
        self.near = False  # a pose checked this tick was near the cell boundary
        self.nearest_pose, self.nearest_gripper = np.zeros(self.dof), 1.0  # the first such pose

    def check(self, stop: StopPlan, gripper: float, lookahead: np.ndarray | None, tick: int) -> str:
        """`stop`: the stopping path planned from the target. Words for the first breach, or ''."""
        self.near = False
        n = self.config.stop_path_checks if stop.duration > 0 else 0
        for k in range(n + 1):
            t = stop.duration * k / n if n else 0.0
            stop.position(t, self._pose)
            breach = self._check_pose(self._pose, gripper)
            if breach:
                return f"{'target' if k == 0 else f'stopping path at {t:.3f} s'}{breach}"
        if lookahead is None or len(lookahead) == 0 or self.config.lookahead_checks == 0:
            return ""
        phase = tick % self.every
        if phase == 0:
            self._cycle_near = False
        ahead = np.asarray(lookahead, dtype=float)
        for row in self.rows(len(ahead), tick):
            np.clip(ahead[row, : self.dof], self.q_low, self.q_high, out=self._pose)
            grip = min(max(float(ahead[row, self.dof]), 0.0), 1.0)
            breach = self._check_pose(self._pose, grip)
            if breach:
                return f"planned motion {row + 1} ticks ahead{breach}"
            self._cycle_near = self._cycle_near or self._pose_near
        if phase == self.every - 1:
            self._ahead_near = self._cycle_near
        self.near = self.near or self._ahead_near or self._cycle_near
        return ""

    def rows(self, n: int, tick: int) -> list[int]:
        """The lookahead rows checked at `tick` out of `n` (see the module's docstring)."""
        checks = self.per_tick
        if n <= checks:
            return list(range(n))
        stride = math.ceil(n / checks)
        if stride % 2 == 0:
            stride += 1 if stride < n else -1
        rows = list(range(tick % stride, n, stride))
        if tick % self.every == 0 and rows[-1] != n - 1:  # the newest row, once per cycle (stride <= n: rows)
            rows.append(n - 1)
        return rows

    def nearest_words(self) -> str:
        """What the first near pose of this tick came closest to (exact distances: call only on a transition)."""
        self.envelope.margin(self.nearest_pose, self.nearest_gripper)
        return self.envelope.boundary_reason()

    def _check_pose(self, q: np.ndarray, gripper: float) -> str:
        """'' or the words after the pose's name (the caller names it only on a breach: no f-string per pose)."""
        found = self.envelope.check(q, gripper)
        if found == BREACH:
            self.envelope.margin(q, gripper)  # the exact distances, for the words
            return f" leaves the safety envelope: {self.envelope.reason()}"
        self._pose_near = found == NEAR
        if self._pose_near and not self.near:
            self.near = True
            self.nearest_pose[:] = q
            self.nearest_gripper = gripper
        return ""
