"""The episode recorder: every servo tick, action step, camera frame and event into one MCAP file.

The servo thread only appends one small frozen record (logs.items: TickItem, FramesItem, ChunkItem, ExecutedItem,
ObjectsItem, LogItem) to a bounded queue (a deque, never a lock wait): `on_tick`, `on_frames`, `record_chunk`,
`record_executed` and `log_event` take about a microsecond and never block; when the queue is full the item is
dropped and counted. A writer thread encodes each item by its type (logs.item_writer) and writes, and closes a chunk and
flushes it to the operating system at least every `flush_period_s`, so a process killed with SIGKILL loses at most
that much plus what was still queued; `logs.reader` recovers every complete chunk of such a file.
"""

from __future__ import annotations

import collections
import os
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from logs import encode
from logs.config import LogConfig, RecordingError
from logs.item_writer import ItemWriter
from logs.items import ChunkItem, ExecutedItem, FramesItem, Item, LogItem, ObjectsItem, TickItem
from logs.metadata import EpisodeInfo
from stack.description import ArmSpec
from stack.core.ticks import TickRecord

__all__ = ["LogConfig", "Recorder", "RecordingError", "RecordingStats", "SafetyView"]


class SafetyView(Protocol):
    """What the recorder reads from the supervisor each tick (duck-typed: logs never import safety)."""

    state: object  # an enum whose .value names the state
    events: list  # items with .tick, .kind, .reason


@dataclass
class RecordingStats:
    path: Path
    messages: dict[str, int] = field(default_factory=dict)
    dropped: int = 0
    error: str | None = None
    writer_cpu_s: float = 0.0  # CPU time the writer thread used (encoding, compression, writing)

    @property
    def total(self) -> int:
        return sum(self.messages.values())


# how loud each supervisor event is on /log (anything else: info)
_SAFETY_LEVELS = {"protective_stop": "error", "estop": "error", "reduced_speed": "warning", "policy_stale": "warning"}


def _lower_this_thread_priority(priority: str) -> None:
    """Let the servo thread win the CPU over the calling (writer) thread. The writer yields the interpreter lock after
    every item, so what is left between the two is the CPU itself: on 2 busy cores (cameras, encoding) recording
    added ~1 ms to the servo's p99 lateness at normal priority, ~0.5 ms at nice +10 ("low"). Not SCHED_IDLE, though
    it measured best on a quiet machine: with two other busy processes the idle writer got no CPU for tenths of a
    second while it held the interpreter lock, and the servo thread waited on it (193 missed ticks in 6 s, lateness
    p99 224 ms, 2 minutes to close the log; nice +10: 6 missed, 6.9 ms). Linux renices the one thread; elsewhere
    that would change the whole process, so it is skipped."""
    if priority == "normal" or not sys.platform.startswith("linux"):
        return
    tid = threading.get_native_id()
    os.setpriority(os.PRIO_PROCESS, tid, min(19, os.getpriority(os.PRIO_PROCESS, tid) + 10))


class Recorder:
    """TickObserver + frame sink + chunk/executed/event inputs, writing `path`. Use as a context manager."""

    def __init__(self, path: Path | str, arm: ArmSpec, info: EpisodeInfo, config: LogConfig = LogConfig(),
                 safety: SafetyView | None = None):
        self.path, self.arm, self.info, self.config, self.safety = Path(path), arm, info, config, safety
        self.stats = RecordingStats(self.path)
        self._queue: collections.deque[Item] = collections.deque()
        self._capacity = config.queue_size
        self._events_seen = 0
        self._open = False
        self._wake = threading.Event()
        self._thread: threading.Thread | None = None
        self._file = None  # the log file, from start() to close()
        self._writer: ItemWriter | None = None  # the writer thread's encoder, from start()

    def watch_safety(self, safety: SafetyView) -> None:
        """Log this supervisor's state every tick and its events as they happen (set before the loop runs)."""
        self.safety, self._events_seen = safety, 0

    # --- servo-thread side: enqueue only -----------------------------------------------------------------------
    def _put(self, item: Item) -> None:
        if not self._open or len(self._queue) >= self._capacity:
            self.stats.dropped += 1
            return
        self._queue.append(item)

    def on_tick(self, record: TickRecord) -> None:
        safety = None
        if self.safety is not None:
            safety = self.safety.state.value
            events = self.safety.events
            while self._events_seen < len(events):
                event = events[self._events_seen]
                self._events_seen += 1
                describe = getattr(event, "describe", None)
                text = describe() if describe else f"tick {event.tick}: {event.kind}: {event.reason}"
                self._put(LogItem(time.time_ns(), getattr(event, "stamp_ns", record.state.stamp_ns),
                                  _SAFETY_LEVELS.get(event.kind, "info"), text, "safety"))
        self._put(TickItem(time.time_ns(), record, np.array(record.proposal.target, dtype=float), safety))

    def on_frames(self, stamp_ns: int, frames: dict[str, np.ndarray]) -> None:
        """FrameSink (sim.cameras): frames are kept by reference until written, so pass arrays you won't reuse."""
        self._put(FramesItem(time.time_ns(), stamp_ns, frames))

    def record_chunk(self, stamp_ns: int, chunk: np.ndarray, step: int = -1) -> None:
        """A policy chunk (H, 7) answering the observation at `stamp_ns` (loop clock), starting at action `step`."""
        self._put(ChunkItem(time.time_ns(), stamp_ns, step, np.array(chunk, dtype=float)))

    def record_executed(self, stamp_ns: int, action: np.ndarray, step: int, valid: bool = True) -> None:
        """The action really executed at action `step` (the approved target sent), stamped at the step's start."""
        self._put(ExecutedItem(time.time_ns(), stamp_ns, step, np.array(action, dtype=float), bool(valid)))

    def record_objects(self, stamp_ns: int, values: np.ndarray) -> None:
        """Flat object poses (the low-dimensional observation) at `stamp_ns`, e.g. from a sim task."""
        self._put(ObjectsItem(time.time_ns(), stamp_ns, np.array(values, dtype=float).ravel()))

    def log_event(self, stamp_ns: int, level: str, text: str, source: str = "stack") -> None:
        """A line on the /log topic (level: debug, info, warning, error, fatal)."""
        if level not in encode.LEVELS:
            raise ValueError(f"log level {level!r} is not one of {sorted(encode.LEVELS)}")
        self._put(LogItem(time.time_ns(), stamp_ns, level, text, source))

    # --- lifecycle ---------------------------------------------------------------------------------------------
    def start(self) -> "Recorder":
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = open(self.path, "wb")
        except OSError as err:
            raise RecordingError(f"cannot create the log {self.path}: {err}; pass a writable --log-dir") from None
        try:
            self._writer = ItemWriter(self._file, self.arm, self.info, self.config, self.stats.messages)
        except BaseException:
            self._file.close()
            raise
        self._open = True
        self._thread = threading.Thread(target=self._write_loop, name=f"recorder:{self.path.name}", daemon=True)
        self._thread.start()
        return self

    def close(self, outcome: dict | None = None) -> RecordingStats:
        """Drain the queue, write the outcome metadata and the MCAP summary; safe to call twice."""
        if not self._open:
            return self.stats
        self._open = False
        self._wake.set()
        self._thread.join()
        try:
            summary = {"dropped": str(self.stats.dropped), "messages": str(self.stats.total)}
            summary.update({k: str(v) for k, v in (outcome or {}).items()})
            self._writer.finish(summary)
        except Exception as err:  # noqa: BLE001 - a broken log must not hide the episode's own result
            self.stats.error = self.stats.error or f"{type(err).__name__}: {err}"
        finally:
            self._file.close()
        return self.stats

    def __enter__(self) -> "Recorder":
        return self.start()

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close({"error": f"{exc_type.__name__}: {exc}"} if exc_type else None)

    # --- writer thread -----------------------------------------------------------------------------------------
    def _write_loop(self) -> None:
        _lower_this_thread_priority(self.config.writer_priority)
        cpu_start = time.thread_time()
        try:
            self._drain_until_closed()
        finally:
            self.stats.writer_cpu_s = time.thread_time() - cpu_start

    def _drain_until_closed(self) -> None:
        last_flush = time.monotonic()
        while True:
            while self._queue:
                item = self._queue.popleft()
                if self.stats.error is None:
                    try:
                        self._writer.write(item)
                    except Exception as err:  # noqa: BLE001 - stop writing, keep the servo loop running
                        self.stats.error = f"{type(err).__name__}: {err}"
                time.sleep(0)  # release the GIL after every item: the servo thread never waits a switch interval
            if self.stats.error is None and time.monotonic() - last_flush >= self.config.flush_period_s:
                try:
                    self._writer.flush()
                except Exception as err:  # noqa: BLE001
                    self.stats.error = f"{type(err).__name__}: {err}"
                last_flush = time.monotonic()
            if not self._open and not self._queue:
                return
            self._wake.wait(min(0.01, self.config.flush_period_s / 2))
