"""The Nova's joint servo as the twin models it: streamed targets, interpolation, velocity limit, tracking lag.

The controller receives a target every servo tick (ServoJ with its `t` parameter) and moves its internal
reference there over `t`, never faster than the joint velocity limit; the drive's position loop then follows that
reference with a lag (MuJoCo position actuators, critically damped, with gravity compensation as on the real arm).
"""

from __future__ import annotations

import numpy as np


class JointServo:
    """Turns sparse joint targets into a per-physics-step reference. Preallocated; no allocation per step."""

    def __init__(self, q0: np.ndarray, v_max: np.ndarray, physics_dt: float):
        self.physics_dt = physics_dt
        self.v_max = np.asarray(v_max, dtype=float).copy()
        self.reference = np.asarray(q0, dtype=float).copy()
        self._start = self.reference.copy()
        self._target = self.reference.copy()
        self._duration = physics_dt
        self._elapsed = 0.0
        self._step = np.zeros_like(self.reference)

    def command(self, target: np.ndarray, duration: float) -> None:
        """Move the reference to `target` over `duration` seconds (at least one physics step)."""
        self._start[:] = self.reference
        self._target[:] = target
        self._duration = max(float(duration), self.physics_dt)
        self._elapsed = 0.0

    def hold(self) -> None:
        """Stop where the reference is now (a controlled stop at the servo level)."""
        self.command(self.reference, self.physics_dt)

    def reset(self, q: np.ndarray) -> None:
        self.reference[:] = q
        self.command(q, self.physics_dt)

    def advance(self) -> np.ndarray:
        """One physics step of the interpolator; returns the reference for the drives."""
        self._elapsed = min(self._elapsed + self.physics_dt, self._duration)
        alpha = self._elapsed / self._duration
        np.subtract(self._target, self._start, out=self._step)
        self._step *= alpha
        self._step += self._start
        self._step -= self.reference  # desired change this step
        limit = self.v_max * self.physics_dt
        np.clip(self._step, -limit, limit, out=self._step)
        self.reference += self._step
        return self.reference
