"""Local polynomial fits of a chunk (Savitzky-Golay): a smoothed position, velocity and acceleration per action.

The executor reaches each action with the chunk's velocity and acceleration there, so it needs them from the rows.
Raw finite differences amplify a policy's row-to-row noise (the second difference of 0.05 deg noise at 25 Hz is
about 1 rad/s^2), and the jerk-limited segments then cannot pass through the rows on time. A least-squares
polynomial over a few neighbouring rows keeps smooth motion (exact for polynomials up to `order`) and filters the
noise. Near the chunk's ends the window is shifted inside the chunk. The fitting matrices are built once per H.
"""

from __future__ import annotations

import numpy as np


class RowFit:
    """Fits of `order` over `window` rows (window 1: the rows as they are, velocity and acceleration zero)."""

    def __init__(self, window: int, order: int, step: float):
        self.window, self.order, self.step = window, order, step
        self._plans: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def _plan(self, horizon: int) -> tuple[np.ndarray, np.ndarray]:
        """(H, 3, w) weights turning each row's window into its (position, velocity, acceleration), and the
        (H, w) row indices of each window."""
        if horizon not in self._plans:
            w = min(self.window, horizon)
            order = min(self.order, w - 1)
            weights = np.zeros((horizon, 3, w))
            index = np.zeros((horizon, w), dtype=int)
            for i in range(horizon):
                first = min(max(i - w // 2, 0), horizon - w)
                index[i] = np.arange(first, first + w)
                offsets = (index[i] - i) * self.step
                vander = np.vander(offsets, order + 1, increasing=True)  # c0 + c1 t + c2 t^2 + ...
                coeffs = np.linalg.pinv(vander)  # (order + 1, w)
                weights[i, 0] = coeffs[0]
                if order >= 1:
                    weights[i, 1] = coeffs[1]
                if order >= 2:
                    weights[i, 2] = 2.0 * coeffs[2]
            self._plans[horizon] = (weights, index)
        return self._plans[horizon]

    def fit(self, rows: np.ndarray) -> np.ndarray:
        """(3, H, D): smoothed position, velocity and acceleration of each row of `rows` (H, D)."""
        weights, index = self._plan(len(rows))
        return np.einsum("ikw,iwd->kid", weights, rows[index])
