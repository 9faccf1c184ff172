"""The MuJoCo model mink solves IK on: the arm's own MJCF, fingers frozen, plus a table plane to keep clear of.

The arm file has no table (the twin's scene adds one, and the stack must not import `sim`), so IK adds its own: a
plane at the table-top height, which forbids the whole half-space below it. That is conservative (the real table
is finite) and it is what a collision check should be. The finger slides are removed (fingers welded at a fixed
opening): IK moves the 6 arm joints only, and mink's configuration vector is then exactly the stack's joint vector.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco

from stack.description import ArmSpec

TABLE_GEOM = "ik_table"


@dataclass(frozen=True)
class CollisionGroups:
    """Geom names mink keeps apart: every pair (a in first, b in second) of each group pair."""

    pairs: tuple[tuple[tuple[str, ...], tuple[str, ...]], ...]


def _geoms_of(spec: mujoco.MjSpec, body: str) -> list[str]:
    names: list[str] = []

    def walk(b) -> None:
        names.extend(g.name for g in b.geoms if g.name)
        for child in b.bodies:
            walk(child)

    walk(spec.body(body))
    return names


def _own_geoms(spec: mujoco.MjSpec, body: str) -> list[str]:
    return [g.name for g in spec.body(body).geoms if g.name]


def build_ik_model(arm: ArmSpec, table_height: float = 0.0, finger_opening: float = 1.0
                   ) -> tuple[mujoco.MjModel, CollisionGroups]:
    """Compile the IK model of `arm` and the geom groups to keep apart (arm vs table, wrist vs upper arm).

    `finger_opening` fixes the welded fingers (1.0 = wide open, the largest envelope: conservative).
    """
    spec = mujoco.MjSpec.from_file(str(arm.mjcf_path))
    for actuator in list(spec.actuators):
        spec.delete(actuator)
    for equality in list(spec.equalities):
        spec.delete(equality)
    for finger in arm.gripper_joints:  # a slide moves its body along its axis: bake that offset in
        joint, body = spec.joint(finger), spec.body(finger)
        body.pos = [p + finger_opening * arm.finger_travel * a for p, a in zip(body.pos, joint.axis)]
        spec.delete(joint)
    spec.worldbody.add_geom(name=TABLE_GEOM, type=mujoco.mjtGeom.mjGEOM_PLANE, pos=[0, 0, table_height],
                            size=[0, 0, 0.05])
    model = spec.compile()

    moving = _geoms_of(spec, "link2")  # everything from the upper arm out can reach the table
    wrist = _geoms_of(spec, "link5")
    upper = _own_geoms(spec, "base_link") + _own_geoms(spec, "link1") + _own_geoms(spec, "link2")
    hand = _geoms_of(spec, "gripper")
    link3 = _own_geoms(spec, "link3")
    # link5 vs link3 and link6 vs link4 overlap at their joints by design (the MJCF excludes them too).
    groups = CollisionGroups(pairs=(
        (tuple(moving), (TABLE_GEOM,)),
        (tuple(wrist), tuple(upper)),
        (tuple(hand), tuple(link3)),
    ))
    return model, groups
