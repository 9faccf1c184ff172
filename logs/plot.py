"""A PNG of two trajectories per joint (original vs replay), drawn with OpenCV: no plotting library needed."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

_WIDTH, _ROW, _MARGIN = 1100, 150, 70
_ORIGINAL, _REPLAY, _AXES, _TEXT = (200, 110, 30), (40, 40, 220), (160, 160, 160), (30, 30, 30)  # BGR


def plot_trajectories(path: Path | str, original: np.ndarray, replayed: np.ndarray, rate_hz: float,
                      names: tuple[str, ...], title: str = "") -> Path:
    """One panel per column: original (blue) and replay (red) against time; joints shown in degrees."""
    rows = original.shape[1]
    image = np.full((_ROW * rows + 40, _WIDTH, 3), 255, np.uint8)
    cv2.putText(image, title, (10, 25), cv2.FONT_HERSHEY_SIMPLEX, 0.6, _TEXT, 1, cv2.LINE_AA)
    n = max(len(original), len(replayed), 2)
    for row in range(rows):
        scale = 1.0 if names[row] == "gripper" else float(np.degrees(1.0))
        a, b = original[:, row] * scale, replayed[:, row] * scale
        top = 40 + row * _ROW + 10
        height, width = _ROW - 30, _WIDTH - _MARGIN - 20
        low = min(a.min(initial=0), b.min(initial=0)) if names[row] == "gripper" else min(a.min(), b.min())
        high = max(a.max(), b.max())
        if high - low < 1e-6:
            low, high = low - 0.5, high + 0.5
        cv2.rectangle(image, (_MARGIN, top), (_MARGIN + width, top + height), _AXES, 1)
        unit = "" if names[row] == "gripper" else " deg"
        cv2.putText(image, f"{names[row]}{unit}", (_MARGIN + 6, top + 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, _TEXT, 1,
                    cv2.LINE_AA)
        digits = 1 if high - low > 1 else 3
        for value, y in ((high, top + 10), (low, top + height)):
            cv2.putText(image, f"{value:.{digits}f}", (5, y), cv2.FONT_HERSHEY_SIMPLEX, 0.4, _TEXT, 1, cv2.LINE_AA)

        def points(series: np.ndarray) -> np.ndarray:
            x = _MARGIN + np.arange(len(series)) * width / (n - 1)
            y = top + height - (series - low) / (high - low) * height
            return np.stack([x, y], axis=1).round().astype(np.int32).reshape(-1, 1, 2)

        cv2.polylines(image, [points(a)], False, _ORIGINAL, 2, cv2.LINE_AA)
        cv2.polylines(image, [points(b)], False, _REPLAY, 1, cv2.LINE_AA)
    seconds = (n - 1) / rate_hz
    cv2.putText(image, f"0 s ... {seconds:.2f} s    blue: original    red: replay", (_MARGIN, image.shape[0] - 8),
                cv2.FONT_HERSHEY_SIMPLEX, 0.45, _TEXT, 1, cv2.LINE_AA)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), image):
        raise OSError(f"could not write the plot {path}")
    return path
