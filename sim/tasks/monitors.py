"""Event detectors: they watch the physics and name what happened ("press:button", "lift:bowl", ...).

Every monitor reads the scene only (never the expert), so the same monitors judge a scripted expert, a teleop
demonstration and a policy rollout. Events fire on edges with hysteresis or a dwell time, so one physical action
gives exactly one event: a button press counts when the cap goes down past the press depth and comes back up; an
object counts as resting only after it has stayed still, out of the fingers, for a while.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from sim.tasks import objects as obj
from sim.tasks.view import SceneView

LIFT_HEIGHT = 0.03  # m above where an object last rested: it has been lifted
REST_SPEED = 0.03  # m/s: below this (and out of the fingers) an object may be resting
REST_DWELL = 0.25  # s an object must stay resting before it counts as placed
PLATE_CENTRED = 0.04  # m: a bowl further than this from the plate's centre is not "on" it
BUTTON_PRESSED = -0.008  # m of cap travel: pressed
BUTTON_RELEASED = -0.003  # m: released again (hysteresis)
WEIGH_DWELL = 1.0  # s the mango must rest on the scale, reading its mass, to count as weighed
WEIGH_TOLERANCE = 0.25  # fraction of the mass the reading may be off (the fingers must have let go)
GRAVITY = 9.81


class Monitor(Protocol):
    def reset(self, view: SceneView) -> None:
        """Take the settled start state as the reference (no event for how things start)."""

    def poll(self, view: SceneView) -> list[str]:
        """Events since the last poll, in order."""


class ButtonPresses:
    """`press:<button>` on each press-release edge of the cap's spring slide."""

    def __init__(self, button: str):
        self.button, self.event = button, f"press:{button}"
        self.pressed = False
        self._qpos = -1

    def reset(self, view: SceneView) -> None:
        self._qpos = view.joint_qpos_index(f"{self.button}_press")
        self.pressed = False

    def displacement(self, view: SceneView) -> float:
        return float(view.data.qpos[self._qpos])

    def poll(self, view: SceneView) -> list[str]:
        travel = self.displacement(view)
        if not self.pressed and travel < BUTTON_PRESSED:
            self.pressed = True
        elif self.pressed and travel > BUTTON_RELEASED:
            self.pressed = False
            return [self.event]
        return []


@dataclass(frozen=True)
class Support:
    """A surface an object can come to rest on: `body` touched, within `radius` (m) of its centre if given."""

    name: str
    body: str
    radius: float | None = None


class Placements:
    """`lift:<object>` when it rises LIFT_HEIGHT above its last rest; `rest:<object>:<support>` when, after a
    lift, it stays still out of the fingers for REST_DWELL (support "table" if it touches none of `supports`)."""

    def __init__(self, movable: str, supports: tuple[Support, ...]):
        self.movable, self.supports = movable, supports
        self.lifted = False
        self.rest_z = 0.0
        self._still_since: float | None = None
        self._body = -1
        self._support_bodies: list[int] = []

    def reset(self, view: SceneView) -> None:
        self._body = view.body(self.movable)
        self._support_bodies = [view.body(s.body) for s in self.supports]
        self.rest_z = float(view.position(self._body)[2])
        self.lifted = False
        self._still_since = None

    def support(self, view: SceneView) -> str:
        """What the object is standing on now."""
        here = view.position(self._body)
        for support, body in zip(self.supports, self._support_bodies):
            if not view.touching(self._body, body):
                continue
            if support.radius is None or np.linalg.norm(here[:2] - view.position(body)[:2]) <= support.radius:
                return support.name
        return "table"

    def poll(self, view: SceneView) -> list[str]:
        z = float(view.position(self._body)[2])
        if not self.lifted:
            if z > self.rest_z + LIFT_HEIGHT:
                self.lifted, self._still_since = True, None
                return [f"lift:{self.movable}"]
            return []
        if view.held(self._body) or view.speed(self._body) > REST_SPEED:
            self._still_since = None
            return []
        if self._still_since is None:
            self._still_since = view.time
        if view.time - self._still_since < REST_DWELL:
            return []
        self.lifted, self.rest_z = False, z
        return [f"rest:{self.movable}:{self.support(view)}"]


class Weighing:
    """`weigh:<object>` once per stay on the scale: resting there, out of the fingers, the reading within
    WEIGH_TOLERANCE of its mass, for WEIGH_DWELL. The reading is the platform's spring deflection (tared at reset)."""

    def __init__(self, movable: str, scale: str, mass: float):
        self.movable, self.scale, self.mass = movable, scale, mass
        self.event = f"weigh:{movable}"
        self.counted = False
        self._since: float | None = None
        self._tare = 0.0
        self._qpos = self._body = self._platform = -1

    def reset(self, view: SceneView) -> None:
        self._qpos = view.joint_qpos_index(f"{self.scale}_platform")
        self._body, self._platform = view.body(self.movable), view.body(f"{self.scale}_platform")
        self._tare = float(view.data.qpos[self._qpos])
        self.counted, self._since = False, None

    def reading(self, view: SceneView) -> float:
        """The scale's reading in kg."""
        return (self._tare - float(view.data.qpos[self._qpos])) * obj.SCALE_STIFFNESS / GRAVITY

    def poll(self, view: SceneView) -> list[str]:
        on_scale = view.touching(self._body, self._platform)
        if not on_scale:
            self.counted, self._since = False, None
            return []
        if self.counted or view.held(self._body) or abs(self.reading(view) - self.mass) > WEIGH_TOLERANCE * self.mass:
            self._since = None
            return []
        if self._since is None:
            self._since = view.time
        if view.time - self._since >= WEIGH_DWELL:
            self.counted = True
            return [self.event]
        return []


class ArmZone:
    """`<event>` when the TCP enters a zone and stays for `dwell` s; no event for where the arm starts.

    With `anchor`, the zone is "at least `away` m horizontally from that body and above `min_z`" (the arm moved
    aside); without, it is "within `near` m of where the TCP was at reset" (the arm back at rest)."""

    def __init__(self, event: str, *, anchor: str | None = None, away: float = 0.0, min_z: float = 0.0,
                 near: float = 0.0, dwell: float = 0.2):
        self.event, self.anchor, self.away, self.min_z, self.near, self.dwell = event, anchor, away, min_z, near, dwell
        self.inside = False
        self._since: float | None = None
        self._anchor = -1
        self._start = np.zeros(3)

    def contains(self, view: SceneView) -> bool:
        tcp = view.tcp()
        if self.anchor is None:
            return bool(np.linalg.norm(tcp - self._start) <= self.near)
        distance = np.linalg.norm(tcp[:2] - view.position(self._anchor)[:2])
        return bool(distance >= self.away and tcp[2] >= self.min_z)

    def reset(self, view: SceneView) -> None:
        if self.anchor is not None:
            self._anchor = view.body(self.anchor)
        self._start = view.tcp().copy()
        self.inside = self.contains(view)
        self._since = None

    def poll(self, view: SceneView) -> list[str]:
        if not self.contains(view):
            self.inside, self._since = False, None
            return []
        if self.inside:
            return []
        if self._since is None:
            self._since = view.time
        if view.time - self._since >= self.dwell:
            self.inside = True
            return [self.event]
        return []
