"""The experts' building blocks: approach, grasp, lift, place, press, carry, go to a pose. Each yields moves.

Skills read object poses from the live scene when the plan reaches them (privileged perception, as a person
watching the table has), so a cycle that starts after a placement grasps the bowl where it actually came to rest.
Heights are TCP heights; the finger tips are `TIP` below the TCP.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from sim.experts.planner import Hold, Move, Reach, ToolPose
from sim.experts.style import Style
from sim.tasks import objects as obj
from sim.tasks.view import SceneView

TIP = 0.015  # m from the TCP down to the finger tips
OPEN_BOWL = 0.9  # opening around a bowl (7.2 cm for its 5.6 cm core)
OPEN_MANGO = 0.95
CLOSED = 0.0  # for pressing the button
# Grip targets a little tighter than the object (5.6 cm bowl = 0.65 open, 5.4 cm mango = 0.63): the finger drive
# squeezes with about 5 N, and letting go starts at once instead of first winding the drive back from 0.
GRIP_BOWL = 0.35
GRIP_MANGO = 0.3
CLOSE_S = 0.35  # s to close on an object before lifting (the gripper ramps ~0.5 s for a full stroke)
RELEASE_S = 0.55  # s after opening: fingers clear, and the object rests long enough to count as placed
PRESS_DEPTH = 0.013  # m the finger tips aim below the cap's top (counts past 8 mm, stop at 15 mm; the arm lags ~2 mm)
# Grasps sit above the object's centre so the finger tips stay 2.5 cm over the table: the safety envelope keeps every
# arm geom 1 cm above it, along the stopping path too (a fast descent that low would be stopped).
GRASP_ABOVE_CENTRE = 0.013  # m


def _move_time(distance: float, base: float = 0.2, speed: float = 0.35) -> float:
    """Wished-for duration of a point-to-point move of `distance` m (a brisk teleop pace; the planner may slow it
    to what the joint limits allow)."""
    return base + distance / speed


def square_yaw(yaw: float) -> float:
    """The grasp yaw closest to 0 that closes the fingers across two faces of a square core turned by `yaw`."""
    return float(yaw - (np.pi / 2) * np.round(yaw / (np.pi / 2)))


def across_yaw(yaw: float) -> float:
    """The grasp yaw closest to 0 that closes the fingers across an object's local y axis (its width)."""
    return float(yaw - np.pi / 2 - np.pi * np.round((yaw - np.pi / 2) / np.pi))


@dataclass
class Context:
    """What a script knows: the live scene, this operator's style, and where the TCP started."""

    view: SceneView
    style: Style
    start: ToolPose
    pose: ToolPose  # where the plan's TCP is (updated by `go`)

    def position(self, body: str) -> np.ndarray:
        return self.view.position(self.view.body(body)).copy()

    def yaw(self, body: str) -> float:
        return self.view.yaw(self.view.body(body))

    def go(self, pose: ToolPose, nominal: float | None = None, gripper: float | None = None, mark: str = "") -> Reach:
        """A reach to `pose`, timed by distance (or `nominal` s) and this operator's speed."""
        distance = float(np.linalg.norm(pose.xyz - self.pose.xyz))
        seconds = nominal if nominal is not None else _move_time(distance)
        self.pose = pose
        return Reach(pose, seconds, gripper, mark, stretch=self.style.stretch(1.0))

    def wait(self, seconds: float, gripper: float | None = None, mark: str = "") -> Hold:
        """Stay put for exactly `seconds` (grip and release times are physics, not pace; pauses come from the
        style already drawn)."""
        return Hold(seconds, gripper, mark)


# --- bowls -------------------------------------------------------------------------------------------------------
def bowl_grasp(ctx: Context, bowl: str) -> ToolPose:
    x, y, z = ctx.position(bowl)
    dx, dy = ctx.style.grasp
    return ToolPose(x + dx, y + dy, z + GRASP_ABOVE_CENTRE, square_yaw(ctx.yaw(bowl)) + ctx.style.yaw)


def approach(ctx: Context, grasp: ToolPose, opening: float, mark: str = "") -> Iterator[Move]:
    """Hover above `grasp` (offset along the fingers' width: a slanted descent), then descend onto it."""
    side = np.array([np.sin(grasp.yaw), -np.cos(grasp.yaw)]) * ctx.style.approach  # along the finger width
    hover = grasp.moved(side[0], side[1], ctx.style.hover)
    yield ctx.go(hover, gripper=opening, mark=mark)
    yield ctx.go(grasp)


def lift_and_return(ctx: Context, bowl: str, plate: str, mark: str = "") -> Iterator[Move]:
    """One cycle from the grasp pose (fingers open around the bowl): close, lift, hold, put back, let go."""
    grasp = ctx.pose
    yield ctx.wait(CLOSE_S, gripper=GRIP_BOWL, mark=mark)
    yield ctx.go(grasp.moved(dz=ctx.style.lift))
    yield ctx.wait(ctx.style.pause())
    px, py, _ = ctx.position(plate)
    dx, dy = ctx.style.grasp + ctx.style.offset()
    yield ctx.go(ToolPose(px + dx, py + dy, grasp.z, grasp.yaw))
    yield ctx.wait(RELEASE_S + ctx.style.pause(), gripper=OPEN_BOWL)


def pick(ctx: Context, bowl: str, mark: str = "") -> Iterator[Move]:
    yield from approach(ctx, bowl_grasp(ctx, bowl), OPEN_BOWL, mark)
    yield ctx.wait(CLOSE_S, gripper=GRIP_BOWL)
    yield ctx.go(ctx.pose.at_z(ctx.style.carry))


def place_on(ctx: Context, plate: str, mark: str = "") -> Iterator[Move]:
    """Carry the held bowl above `plate`, set it down, let go and rise."""
    px, py, _ = ctx.position(plate)
    dx, dy = ctx.style.offset()
    down = obj.PLATE_TOP + obj.BOWL_HALF_HEIGHT + GRASP_ABOVE_CENTRE + 0.002
    yield ctx.go(ToolPose(px + dx, py + dy, ctx.style.carry, ctx.pose.yaw), mark=mark)
    yield ctx.go(ctx.pose.at_z(down))
    yield ctx.wait(RELEASE_S, gripper=OPEN_BOWL)
    yield ctx.go(ctx.pose.moved(dz=ctx.style.hover))


def rise(ctx: Context) -> Iterator[Move]:
    yield ctx.go(ctx.pose.moved(dz=ctx.style.hover))


def back_to_rest(ctx: Context, mark: str = "rest") -> Iterator[Move]:
    yield ctx.go(ctx.start, gripper=1.0, mark=mark)
    yield ctx.wait(0.3)  # the rest event needs 0.2 s there


# --- button ------------------------------------------------------------------------------------------------------
def button_hover(ctx: Context, button: str) -> ToolPose:
    """Above the cap, fingers closed; one pose per episode (the repeated presses come back to exactly it)."""
    x, y, _ = ctx.position(button)
    cap_top = obj.BUTTON_BASE_TOP + 2 * obj.BUTTON_CAP_HALF_HEIGHT
    return ToolPose(x, y, cap_top + TIP + ctx.style.hover * 0.6, square_yaw(ctx.yaw(button)))


def press(ctx: Context, hover: ToolPose, mark: str = "") -> Iterator[Move]:
    """From the hover: down past the press depth, hold, back up to the same hover, pause there."""
    cap_top = obj.BUTTON_BASE_TOP + 2 * obj.BUTTON_CAP_HALF_HEIGHT
    down = hover.at_z(cap_top - PRESS_DEPTH + TIP)
    yield ctx.go(down, mark=mark)
    yield ctx.wait(ctx.style.pause(0.1))
    yield ctx.go(hover)
    yield ctx.wait(ctx.style.pause(0.25))  # at rest above the button: the aliased stage


# --- mango, scale, basket ----------------------------------------------------------------------------------------
def mango_grasp(ctx: Context, mango: str) -> ToolPose:
    x, y, z = ctx.position(mango)
    dx, dy = ctx.style.grasp
    return ToolPose(x + dx, y + dy, z + GRASP_ABOVE_CENTRE, across_yaw(ctx.yaw(mango)) + ctx.style.yaw)


def above(ctx: Context, body: str, z: float) -> ToolPose:
    x, y, _ = ctx.position(body)
    return ToolPose(x, y, z, ctx.pose.yaw)
