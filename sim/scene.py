"""The twin's world: the arm's MJCF included into a table scene, plus whatever objects a task adds.

The arm file is passed to MuJoCo through its in-memory asset table, so the scene needs no path games and the arm
description stays the one file Pinocchio also reads.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco

from stack.description import ArmSpec

TABLE_TOP_Z = 0.0  # the arm is bolted to the table top; the base frame is the world frame
TABLE_HALF_EXTENTS = (0.65, 0.75, 0.02)  # m
TABLE_CENTER_XY = (0.35, -0.1)


@dataclass(frozen=True)
class SceneParts:
    """XML a task adds to the base scene (objects, their assets, extra contact rules)."""

    worldbody: str = ""
    assets: str = ""
    contact: str = ""


def scene_xml(arm: ArmSpec, parts: SceneParts = SceneParts()) -> str:
    hx, hy, hz = TABLE_HALF_EXTENTS
    cx, cy = TABLE_CENTER_XY
    return f"""<mujoco model="{arm.name}_table">
  <include file="{arm.name}.xml"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <visual>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.55 0.55 0.55" specular="0.1 0.1 0.1"/>
    <quality shadowsize="0"/>
    <global offwidth="1280" offheight="960"/>
  </visual>
  <asset>
    <texture name="wood" type="2d" builtin="checker" rgb1="0.62 0.5 0.38" rgb2="0.56 0.45 0.34" width="256" height="256"/>
    <material name="table" texture="wood" texrepeat="8 8" texuniform="true" rgba="1 1 1 1"/>
    <material name="floor" rgba="0.3 0.32 0.35 1"/>
    {parts.assets}
  </asset>
  <worldbody>
    <light name="top" pos="0.4 -0.1 2.0" dir="0 0 -1" directional="true" castshadow="false"/>
    <geom name="floor" type="plane" pos="0 0 -0.75" size="3 3 0.1" material="floor"/>
    <geom name="table" type="box" pos="{cx} {cy} {TABLE_TOP_Z - hz}" size="{hx} {hy} {hz}" material="table"/>
    {parts.worldbody}
  </worldbody>
  <contact>
    <exclude body1="world" body2="base_link"/>
    {parts.contact}
  </contact>
</mujoco>
"""


def load_scene(arm: ArmSpec, parts: SceneParts = SceneParts()) -> mujoco.MjModel:
    """Compile the scene; a broken task fragment gets MuJoCo's message plus the arm it was compiled for."""
    assets = {f"{arm.name}.xml": arm.mjcf_path.read_bytes()}
    try:
        return mujoco.MjModel.from_xml_string(scene_xml(arm, parts), assets=assets)
    except ValueError as err:
        raise ValueError(f"scene for {arm.name} does not compile: {err}") from None
