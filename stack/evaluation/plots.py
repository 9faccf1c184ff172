"""Bar charts like the paper's figures: success rate per method (bars) and task (groups), the Wilson interval as a
whisker, the step limit in parentheses under each task name. Drawn with OpenCV, as logs/plot.py draws (no plotting
library needed)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

_COLOURS = [(200, 120, 40), (60, 160, 240), (90, 170, 90), (60, 60, 200), (170, 90, 170), (40, 190, 200),
            (130, 130, 130), (20, 100, 160), (160, 160, 40), (100, 60, 30), (200, 200, 120)]  # BGR
_TEXT, _AXES, _GRID = (30, 30, 30), (120, 120, 120), (225, 225, 225)
_FONT = cv2.FONT_HERSHEY_SIMPLEX
PLOT_HEIGHT = 320  # px from 0 to 100 %


def bar_chart(summary: dict, path: Path, title: str = "") -> Path:
    tasks = list(summary)
    variants: list[str] = []
    for entry in summary.values():
        variants += [v for v in entry["variants"] if v not in variants]
    left, right, top, bottom, plot_h = 70, 30, 60, 90, PLOT_HEIGHT
    group = max(60, 26 * len(variants) + 24)
    width = left + right + group * len(tasks)
    legend_rows = (len(variants) + 2) // 3
    title_w = cv2.getTextSize(title, _FONT, 0.6, 1)[0][0] + 20  # 10 px either side
    image = np.full((top + plot_h + bottom + 22 * legend_rows, max(width, 520, title_w), 3), 255, np.uint8)
    cv2.putText(image, title, (10, 28), _FONT, 0.6, _TEXT, 1, cv2.LINE_AA)
    y0 = top + plot_h
    for pct in range(0, 101, 20):
        y = y0 - int(plot_h * pct / 100)
        cv2.line(image, (left, y), (left + group * len(tasks), y), _GRID if pct else _AXES, 1)
        cv2.putText(image, f"{pct}", (left - 36, y + 5), _FONT, 0.45, _TEXT, 1, cv2.LINE_AA)
    cv2.putText(image, "success %", (8, top - 12), _FONT, 0.45, _TEXT, 1, cv2.LINE_AA)
    bar_w = (group - 24) // max(1, len(variants))
    for i, task in enumerate(tasks):
        gx = left + i * group + 12
        for j, name in enumerate(variants):
            row = summary[task]["variants"].get(name)
            if row is None:
                continue
            x = gx + j * bar_w
            h = int(plot_h * row["success_rate"])
            cv2.rectangle(image, (x, y0 - h), (x + bar_w - 3, y0), _COLOURS[j % len(_COLOURS)], -1)
            low, high = row["wilson95"]
            cx = x + (bar_w - 3) // 2
            cv2.line(image, (cx, y0 - int(plot_h * low)), (cx, y0 - int(plot_h * high)), _TEXT, 1)
            label = f"{100 * row['success_rate']:.0f}"
            cv2.putText(image, label, (x, y0 - h - 6), _FONT, 0.35, _TEXT, 1, cv2.LINE_AA)
        centre = left + i * group + group // 2
        b = summary[task].get("step_limit")
        for k, text in enumerate((task, f"({b})" if b else "")):
            size = cv2.getTextSize(text, _FONT, 0.5, 1)[0][0]
            cv2.putText(image, text, (centre - size // 2, y0 + 22 + 20 * k), _FONT, 0.5, _TEXT, 1, cv2.LINE_AA)
    for j, name in enumerate(variants):
        label = next(e["variants"][name]["label"] for e in summary.values() if name in e["variants"])
        x, y = 10 + (j % 3) * 170, y0 + bottom - 10 + 22 * (j // 3)
        cv2.rectangle(image, (x, y - 10), (x + 14, y + 2), _COLOURS[j % len(_COLOURS)], -1)
        cv2.putText(image, label, (x + 20, y + 1), _FONT, 0.42, _TEXT, 1, cv2.LINE_AA)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), image):
        raise OSError(f"could not write {path}")
    return path


def write_figures(summary: dict, folder: Path) -> list[Path]:
    """One figure for the real-robot tasks (R*), one for LIBERO-Mem (T*), as the paper splits them."""
    out = []
    for prefix, title in (("R", "Real-robot tasks on the twin: success under the task's step limit"),
                          ("T", "LIBERO-Mem tasks on the twin: success under the task's step limit")):
        part = {t: e for t, e in summary.items() if t.startswith(prefix)}
        if part:
            out.append(bar_chart(part, folder / f"success_{prefix}.png", title))
    return out
