"""The recorder's settings (the `[log]` section of the run config) and its one error."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from stack.core import defaults
from stack.core.errors import StackError
from stack.core.settings import require


class RecordingError(StackError, RuntimeError):
    """The log could not be written (disk full, bad path); the episode itself was not affected."""


@dataclass(frozen=True)
class LogConfig:
    enabled: bool = True  # record every main-job episode
    dir: str = defaults.LOG_DIR  # logs go to <dir>/<UTC time>_<robot>/episode.mcap
    queue_size: int = 8192  # items waiting for the writer before new ones are dropped (and counted)
    flush_period_s: float = 0.25  # a chunk is closed and flushed at least this often: the most a crash can lose
    jpeg_quality: int = 90
    transforms_rate_hz: float = 25.0  # link poses for Foxglove's 3D panel; 0 turns them off
    # derive the executed action per action step from the ticks at this rate; 0 when an executor taps them
    action_rate_hz: float = defaults.ACTION_RATE_HZ
    compression: Literal["zstd", "lz4", "none"] = "zstd"
    # the writer thread's CPU priority (Linux; elsewhere "normal"): "low" renices it +10, "normal" leaves it at the
    # servo thread's. No SCHED_IDLE: with other processes busy it starved holding the interpreter lock and stalled the
    # servo loop for tenths of a second. docs/logs.md has the figures.
    writer_priority: Literal["low", "normal"] = "low"
    # the rig calibration file (stack/description/rig.py): logged CameraCalibration and optical frames come from it
    # for the cameras it holds; "" = the MJCF's cameras (a centred pinhole of the declared fovy)
    rig: str = ""

    def __post_init__(self):
        require(self.dir != "", "log.dir", "must not be empty", "use e.g. 'runs'")
        require(16 <= self.queue_size <= 1_000_000, "log.queue_size", f"must be in [16, 1e6], got {self.queue_size}",
                "use 8192")
        require(0.01 <= self.flush_period_s <= 1.0, "log.flush_period_s",
                f"must be in [0.01, 1] s (a crash loses at most this much), got {self.flush_period_s}", "use 0.25")
        require(1 <= self.jpeg_quality <= 100, "log.jpeg_quality", f"must be in [1, 100], got {self.jpeg_quality}",
                "use 90")
        require(0 <= self.transforms_rate_hz <= 1000, "log.transforms_rate_hz",
                f"must be in [0, 1000] Hz, got {self.transforms_rate_hz}", "use 25, or 0 for none")
        require(0 <= self.action_rate_hz <= 1000, "log.action_rate_hz",
                f"must be in [0, 1000] Hz, got {self.action_rate_hz}",
                f"use {defaults.ACTION_RATE_HZ:g}, or 0 when an executor records")
