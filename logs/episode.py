"""An episode read back from its log: the servo-rate ticks, the action steps, chunks, frames, object poses, events.

Everything is numpy arrays on the loop clock (the `stamp_ns` each message carries), so streams recorded at
different rates line up by time. `logs.training` turns an episode into training arrays at the action rate.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from logs import schemas
from logs.encode import decode_jpeg
from logs.reader import LogReader


@dataclass(frozen=True, eq=False)
class Ticks:
    """One row per servo tick. q and approved/proposed hold 6 joints (rad) + the gripper opening."""

    tick: np.ndarray  # (N,) int
    t: np.ndarray  # (N,) s since the loop started
    stamp_ns: np.ndarray  # (N,) int64, loop clock
    q: np.ndarray  # (N, 7) measured
    dq: np.ndarray  # (N, 6) measured joint velocities
    approved: np.ndarray  # (N, 7) sent after safety
    proposed: np.ndarray  # (N, 7) asked for by the source
    safety: np.ndarray  # (N,) str: the supervisor state
    mode: np.ndarray  # (N,) str: the robot mode

    def __len__(self) -> int:
        return len(self.tick)


@dataclass(frozen=True, eq=False)
class Steps:
    """One row per action step: the action really executed, stamped at the step's start."""

    step: np.ndarray  # (M,) int
    stamp_ns: np.ndarray  # (M,) int64
    executed: np.ndarray  # (M, 7)
    valid: np.ndarray  # (M,) bool

    def __len__(self) -> int:
        return len(self.step)


@dataclass(frozen=True, eq=False)
class Chunks:
    stamp_ns: np.ndarray  # (K,)
    step: np.ndarray  # (K,)
    actions: list[np.ndarray]  # K arrays (H, 7)


@dataclass(frozen=True, eq=False)
class Frames:
    """JPEG frames of one camera; decoded on demand (an episode's frames stay small in memory)."""

    stamp_ns: np.ndarray  # (F,)
    jpeg: list[bytes]

    def image(self, index: int) -> np.ndarray:
        return decode_jpeg(self.jpeg[index])

    def __len__(self) -> int:
        return len(self.jpeg)


@dataclass(frozen=True, eq=False)
class Episode:
    path: Path
    metadata: dict[str, dict[str, str]]
    complete: bool  # the log was finished (False: recovered from a crash)
    problem: str  # why reading stopped early, if it did
    ticks: Ticks
    steps: Steps
    chunks: Chunks
    frames: dict[str, Frames] = field(default_factory=dict)
    objects: tuple[np.ndarray, np.ndarray] | None = None  # (stamp_ns (P,), values (P, k))
    events: list[tuple[int, int, str, str]] = field(default_factory=list)  # (stamp_ns, level, source, text)

    def info(self, key: str, default: str = "") -> str:
        return self.metadata.get("episode", {}).get(key, default)

    @property
    def task(self) -> str:
        return self.info("task")

    @property
    def instruction(self) -> str:
        return self.info("instruction")

    @property
    def servo_rate_hz(self) -> float:
        return float(self.info("servo_rate_hz", "125.0"))

    @property
    def action_rate_hz(self) -> float:
        return float(self.info("action_rate_hz", "0") or 0)

    @property
    def outcome(self) -> dict[str, str]:
        return self.metadata.get("outcome", {})

    @property
    def success(self) -> bool | None:
        """The outcome's `success`, None where the episode did not say (or crashed before it could)."""
        value = self.outcome.get("success")
        return None if value is None else value == "True"


def _joints(message) -> tuple[list[float], list[float]]:
    return [j.position for j in message.joints], [j.velocity for j in message.joints]


def load_episode(path: Path | str) -> Episode:
    """Read every stream of a log (finished or recovered) into arrays."""
    reader = LogReader(path)
    measured, velocity, approved, proposed, servo = [], [], [], [], []
    executed, chunks, objects, events = [], [], [], []
    frames: dict[str, tuple[list[int], list[bytes]]] = {}
    for message in reader.messages():
        topic = message.topic
        if topic == schemas.JOINT_STATES:
            q, dq = _joints(reader.decode(message))
            measured.append(q)
            velocity.append(dq[:6])
        elif topic == schemas.APPROVED:
            approved.append(_joints(reader.decode(message))[0])
        elif topic == schemas.PROPOSED:
            proposed.append(_joints(reader.decode(message))[0])
        elif topic == schemas.SERVO:
            servo.append(reader.decode(message))
        elif topic == schemas.EXECUTED:
            executed.append(reader.decode(message))
        elif topic == schemas.CHUNK:
            chunks.append(reader.decode(message))
        elif topic == schemas.OBJECTS:
            objects.append(reader.decode(message))
        elif topic == schemas.LOG:
            entry = reader.decode(message)
            events.append((message.publish_time_ns, entry.level, entry.name, entry.message))
        elif (camera := schemas.camera_of(topic)) is not None:
            stamps, data = frames.setdefault(camera, ([], []))
            stamps.append(message.publish_time_ns)
            data.append(reader.decode(message).data)
    n = min(len(measured), len(approved), len(proposed), len(servo))  # a crash may cut one tick's messages short
    ticks = Ticks(
        tick=np.array([s["tick"] for s in servo[:n]], dtype=np.int64),
        t=np.array([s["t"] for s in servo[:n]], dtype=float),
        stamp_ns=np.array([s["stamp_ns"] for s in servo[:n]], dtype=np.int64),
        q=np.array(measured[:n], dtype=float).reshape(n, 7),
        dq=np.array(velocity[:n], dtype=float).reshape(n, 6),
        approved=np.array(approved[:n], dtype=float).reshape(n, 7),
        proposed=np.array(proposed[:n], dtype=float).reshape(n, 7),
        safety=np.array([str(s["safety"]) for s in servo[:n]], dtype=object),
        mode=np.array([s["mode"] for s in servo[:n]], dtype=object),
    )
    executed.sort(key=lambda e: e["step"])
    steps = Steps(
        step=np.array([e["step"] for e in executed], dtype=np.int64),
        stamp_ns=np.array([e["stamp_ns"] for e in executed], dtype=np.int64),
        executed=np.array([e["action"] for e in executed], dtype=float).reshape(len(executed), 7),
        valid=np.array([e["valid"] for e in executed], dtype=bool),
    )
    chunk_set = Chunks(np.array([c["stamp_ns"] for c in chunks], dtype=np.int64),
                       np.array([c["step"] for c in chunks], dtype=np.int64),
                       [np.array(c["actions"], dtype=float) for c in chunks])
    object_poses = None
    if objects:
        object_poses = (np.array([o["stamp_ns"] for o in objects], dtype=np.int64),
                        np.array([o["values"] for o in objects], dtype=float))
    return Episode(
        path=Path(path), metadata=reader.metadata, complete=reader.complete, problem=reader.problem, ticks=ticks,
        steps=steps, chunks=chunk_set,
        frames={cam: Frames(np.array(s, dtype=np.int64), d) for cam, (s, d) in frames.items()},
        objects=object_poses, events=events,
    )


def derive_steps(ticks: Ticks, action_rate_hz: float) -> Steps:
    """Action steps from the ticks alone, by the recorder's rule: step k covers loop time [k/rate, (k+1)/rate);
    its executed action is the approved target of its first tick (the tick it is due), stamped there."""
    index = np.floor(ticks.t * action_rate_hz + 1e-6).astype(np.int64)
    if len(index) == 0:
        return Steps(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 7)), np.zeros(0, bool))
    first = np.concatenate([[0], np.flatnonzero(np.diff(index)) + 1])
    return Steps(index[first], ticks.stamp_ns[first], ticks.approved[first], np.ones(len(first), bool))


def hold_indices(sample_stamps: np.ndarray, query_stamps: np.ndarray) -> np.ndarray:
    """For each query time, the last sample at or before it (zero-order hold); the first sample before any."""
    index = np.searchsorted(sample_stamps, query_stamps, side="right") - 1
    return np.clip(index, 0, max(len(sample_stamps) - 1, 0))
