"""Seeded, randomised object layouts: sample poses within documented ranges and put the objects there.

A task's layout is a function of a numpy Generator returning one `Placement` per object, so a seed fixes an
episode's start exactly. `apply_layout` writes fixtures into `model.body_pos`/`body_quat` and movables into their
free joints' `qpos`.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from sim.tasks.objects import ObjectXml


@dataclass(frozen=True)
class Region:
    """A uniform box of start poses: x, y (m, base frame) and yaw (rad) ranges."""

    x: tuple[float, float]
    y: tuple[float, float]
    yaw: tuple[float, float] = (0.0, 0.0)

    def sample(self, rng: np.random.Generator) -> tuple[float, float, float]:
        return (float(rng.uniform(*self.x)), float(rng.uniform(*self.y)), float(rng.uniform(*self.yaw)))

    def describe(self) -> str:
        return (f"x {self.x[0]:.2f}..{self.x[1]:.2f} m, y {self.y[0]:.2f}..{self.y[1]:.2f} m, "
                f"yaw {np.degrees(self.yaw[0]):.0f}..{np.degrees(self.yaw[1]):.0f} deg")


@dataclass(frozen=True)
class Placement:
    """Where one object starts: the body origin (a fixture's z is 0: it stands on the table) and its yaw."""

    x: float
    y: float
    z: float = 0.0
    yaw: float = 0.0


def yaw_quat(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def apply_layout(model: mujoco.MjModel, data: mujoco.MjData, objects: tuple[ObjectXml, ...],
                 placements: dict[str, Placement]) -> None:
    """Put every object where `placements` says; every object must be placed (a missing one is a task bug)."""
    missing = {o.name for o in objects} - set(placements)
    if missing:
        raise ValueError(f"layout places no pose for {sorted(missing)}")
    for obj in objects:
        p = placements[obj.name]
        quat = yaw_quat(p.yaw)
        if obj.movable:
            joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, obj.name)
            adr, dof = model.jnt_qposadr[joint], model.jnt_dofadr[joint]
            data.qpos[adr:adr + 3] = (p.x, p.y, p.z)
            data.qpos[adr + 3:adr + 7] = quat
            data.qvel[dof:dof + 6] = 0.0
        else:
            body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, obj.name)
            model.body_pos[body] = (p.x, p.y, p.z)
            model.body_quat[body] = quat
    mujoco.mj_forward(model, data)


def spaced(rng: np.random.Generator, regions: dict[str, Region], min_distance: float,
           tries: int = 200) -> dict[str, tuple[float, float, float]]:
    """Sample one pose per region with every pair of objects at least `min_distance` apart (rejection sampling)."""
    for _ in range(tries):
        poses = {name: region.sample(rng) for name, region in regions.items()}
        xy = np.array([p[:2] for p in poses.values()])
        gaps = np.linalg.norm(xy[:, None] - xy[None], axis=-1) + np.eye(len(xy)) * 1e9
        if gaps.min() >= min_distance:
            return poses
    raise ValueError(f"could not place {sorted(regions)} {min_distance} m apart in {tries} tries; widen the regions")
