"""The MuJoCo twin of one Nova: fixed-timestep physics, the Nova-like joint servo, and the gripper.

The twin owns time: `step_to(t)` advances physics in fixed steps, which is how the control loop is paced in
simulation (see `sim.clock.TwinClock`). Everything is SI: rad, m, s; the gripper is an opening in [0, 1].
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from sim.scene import SceneParts, load_scene
from sim.servo import JointServo
from stack.description import ArmSpec
from stack.core.settings import require


@dataclass(frozen=True)
class TwinConfig:
    physics_dt: float = 0.002  # s; the servo period must be a whole number of physics steps
    gripper_speed: float = 2.0  # opening units per second (full stroke in 0.5 s)

    def __post_init__(self):
        require(0 < self.physics_dt <= 0.01, "twin.physics_dt", f"must be in (0, 0.01] s, got {self.physics_dt}",
                "use 0.002 (500 Hz) or 0.001")
        require(self.gripper_speed > 0, "twin.gripper_speed", f"must be > 0, got {self.gripper_speed}",
                "use 2.0 (full stroke in 0.5 s)")


class Twin:
    """Physics of the arm on its table. Not thread-safe: one owner steps it (the loop, or the emulator thread)."""

    def __init__(self, arm: ArmSpec, config: TwinConfig = TwinConfig(), parts: SceneParts = SceneParts()):
        self.arm, self.config = arm, config
        self.model = load_scene(arm, parts)
        self.model.opt.timestep = config.physics_dt
        self.data = mujoco.MjData(self.model)
        self._qpos = np.array([self.model.jnt_qposadr[self._joint(n)] for n in arm.joint_names])
        self._qvel = np.array([self.model.jnt_dofadr[self._joint(n)] for n in arm.joint_names])
        self._fingers_qpos = np.array([self.model.jnt_qposadr[self._joint(n)] for n in arm.gripper_joints])
        self._arm_act = np.array([self._actuator(n) for n in arm.joint_names])
        self._grip_act = self._actuator("gripper")
        base = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "base_link")
        self._arm_bodies = {b for b in range(self.model.nbody) if self.model.body_rootid[b] == base}
        self._finger_bodies = {mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, n) for n in arm.gripper_joints}
        # Per geom, for arm_contacts: on the arm, on a finger, on an object (neither the arm nor the world).
        bodies = self.model.geom_bodyid.tolist()
        self._geom_arm = [b in self._arm_bodies for b in bodies]
        self._geom_finger = [b in self._finger_bodies for b in bodies]
        self._geom_object = [b not in self._arm_bodies and b != 0 for b in bodies]
        self._geom_names = [self.model.geom(g).name for g in range(self.model.ngeom)]
        self.servo = JointServo(arm.home, arm.v_max, config.physics_dt)
        self._gripper_target = 1.0
        self._gripper_ref = 1.0
        self.reset(arm.home, gripper=1.0)

    def _joint(self, name: str) -> int:
        index = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if index < 0:
            raise ValueError(f"joint {name!r} not in the {self.arm.name} model")
        return index

    def _actuator(self, name: str) -> int:
        index = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
        if index < 0:
            raise ValueError(f"actuator {name!r} not in the {self.arm.name} model")
        return index

    # --- state -------------------------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return float(self.data.time)

    def joint_positions(self) -> np.ndarray:
        return self.data.qpos[self._qpos].copy()

    def joint_velocities(self) -> np.ndarray:
        return self.data.qvel[self._qvel].copy()

    def gripper_opening(self) -> float:
        """Measured opening in [0, 1] from the left finger's slide."""
        return min(max(float(self.data.qpos[self._fingers_qpos[0]]) / self.arm.finger_travel, 0.0), 1.0)

    def in_collision(self) -> bool:
        """What the controller's collision detection would see: the arm touching itself, the table or an object.

        Finger pads touching an object are a grasp, not a collision.
        """
        return bool(self.data.ncon) and bool(self._arm_contact_geoms(first=True))

    def arm_contacts(self) -> list[tuple[str, str]]:
        """(geom, geom) names of the contacts `in_collision` counts, in MuJoCo's contact order."""
        names = self._geom_names
        return [(names[a], names[b]) for a, b in self._arm_contact_geoms()] if self.data.ncon else []

    def _arm_contact_geoms(self, first: bool = False) -> list[tuple[int, int]]:
        """(geom1, geom2) of the contacts with an arm geom on either side, less a finger's touch of an object (a
        grasp); `first`: stop at the first. Per-geom flags precomputed as Python lists: reading each contact's struct
        cost ~0.15 ms a tick at no contacts at all (~15 us a contact)."""
        arm, finger, thing = self._geom_arm, self._geom_finger, self._geom_object
        found = []
        contact = self.data.contact
        for a, b in zip(contact.geom1.tolist(), contact.geom2.tolist()):
            arm1, arm2 = arm[a], arm[b]
            if not (arm1 or arm2):
                continue
            mine, other = (a, b) if arm1 else (b, a)
            if finger[mine] and thing[other] and not (arm1 and arm2):
                continue
            found.append((a, b))
            if first:
                break
        return found

    # --- commands ----------------------------------------------------------------------------------------------
    def reset(self, q: np.ndarray, gripper: float = 1.0) -> None:
        """Put the arm at rest at `q` with the gripper at `gripper`; objects go back to their model poses."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self._qpos] = q
        self.data.qpos[self._fingers_qpos] = gripper * self.arm.finger_travel
        self.servo.reset(np.asarray(q, dtype=float))
        self._gripper_target = self._gripper_ref = float(gripper)
        self.data.ctrl[self._arm_act] = q
        self.data.ctrl[self._grip_act] = gripper * self.arm.finger_travel
        mujoco.mj_forward(self.model, self.data)

    def command(self, q: np.ndarray, gripper: float, duration: float) -> None:
        """Stream one servo target: reach `q` over `duration` s (ServoJ's t), gripper towards `gripper`."""
        self.servo.command(q, duration)
        self._gripper_target = float(gripper)

    def hold(self) -> None:
        self.servo.hold()
        self._gripper_target = self._gripper_ref

    # --- time --------------------------------------------------------------------------------------------------
    def step(self) -> None:
        """One physics step: servo interpolation, drives, gripper, then MuJoCo."""
        self.data.ctrl[self._arm_act] = self.servo.advance()
        max_step = self.config.gripper_speed * self.config.physics_dt
        # (min/max on floats: np.clip of one scalar cost ~6 us, a fifth of a physics step)
        self._gripper_ref += min(max(self._gripper_target - self._gripper_ref, -max_step), max_step)
        self.data.ctrl[self._grip_act] = self._gripper_ref * self.arm.finger_travel
        mujoco.mj_step(self.model, self.data)

    def step_to(self, t: float) -> int:
        """Advance physics until sim time reaches `t` (s); returns the number of steps taken."""
        steps = 0
        # Half a step of slack so float rounding never adds a spurious step.
        while self.data.time + 0.5 * self.config.physics_dt < t:
            self.step()
            steps += 1
        return steps
