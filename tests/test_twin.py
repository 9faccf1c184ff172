"""The twin: fixed-step physics, a Nova-like servo (streamed targets, lag, velocity limit), gripper, cameras."""

import mujoco
import numpy as np
import pytest

from sim.render import CameraRig
from sim.servo import JointServo
from sim.tasks import make_task
from sim.twin import Twin, TwinConfig
from stack.core.errors import ConfigError


def test_time_advances_in_fixed_physics_steps(arm):
    twin = Twin(arm, TwinConfig(physics_dt=0.002))
    assert twin.step_to(0.008) == 4  # one 125 Hz servo period
    assert twin.time == pytest.approx(0.008)
    assert twin.step_to(0.008) == 0  # already there: no spurious step
    assert twin.step_to(0.1) == 46


def test_gravity_compensated_servo_holds_the_home_pose(arm):
    twin = Twin(arm)
    twin.step_to(2.0)
    assert np.abs(twin.joint_positions() - arm.home).max() < np.radians(0.05)
    assert np.abs(twin.joint_velocities()).max() < 1e-3


def test_servo_reference_never_exceeds_the_velocity_limit_and_the_joints_follow(arm):
    twin = Twin(arm)
    target = arm.home + np.array([1.0, -0.5, 0.5, 1.0, 1.0, 1.0])
    twin.command(target, gripper=1.0, duration=0.008)  # an impossible request: far target in one period
    reference_speed, measured_speed = 0.0, 0.0
    previous = twin.servo.reference.copy()
    while twin.time < 3.0:
        twin.step()
        reference_speed = max(reference_speed, np.abs(twin.servo.reference - previous).max() / twin.config.physics_dt)
        previous = twin.servo.reference.copy()
        measured_speed = max(measured_speed, np.abs(twin.joint_velocities()).max())
    assert reference_speed <= arm.v_max[0] * (1 + 1e-9)
    assert reference_speed > 0.99 * arm.v_max[0]  # it did saturate
    assert measured_speed <= 1.05 * arm.v_max[0]  # the drives follow without running away
    assert np.abs(twin.joint_positions() - target).max() < np.radians(0.05)


def test_streamed_ramp_is_tracked_with_a_bounded_lag(arm):
    twin = Twin(arm)
    speed, period = 0.5, 0.008
    errors = []
    for k in range(250):
        target = arm.home + speed * (k + 1) * period
        twin.command(target, 1.0, period)
        twin.step_to((k + 1) * period)
        errors.append(target - twin.joint_positions())
    lag_s = np.array(errors)[-50:].mean(axis=0) / speed
    assert np.all(lag_s > 0.005)  # a real servo lags: the twin must not be a teleport
    assert np.all(lag_s < 0.08)  # ...but by tens of milliseconds, as the Nova's ServoJ does


def test_servo_interpolates_over_the_commanded_duration():
    servo = JointServo(np.zeros(2), v_max=np.array([10.0, 10.0]), physics_dt=0.001)
    servo.command(np.array([0.01, -0.02]), duration=0.004)
    steps = [servo.advance().copy() for _ in range(6)]
    np.testing.assert_allclose(steps[0], [0.0025, -0.005])
    np.testing.assert_allclose(steps[3], [0.01, -0.02])
    np.testing.assert_allclose(steps[5], [0.01, -0.02])  # and stays


def test_gripper_opens_and_closes_at_its_speed(arm):
    twin = Twin(arm)
    assert twin.gripper_opening() == pytest.approx(1.0, abs=0.01)
    twin.command(arm.home, gripper=0.0, duration=0.008)
    twin.step_to(0.2)
    assert 0.3 < twin.gripper_opening() < 0.9  # still closing: 2 strokes/s
    twin.step_to(1.0)
    assert twin.gripper_opening() == pytest.approx(0.0, abs=0.02)


def test_collision_with_the_table_is_reported(arm):
    twin = Twin(arm)
    assert not twin.in_collision()
    down = arm.home.copy()
    down[1] -= 0.9  # swing the shoulder forward and down into the table
    twin.command(down, 1.0, 1.0)
    twin.step_to(1.5)
    assert twin.in_collision()
    assert any("table" in pair for pair in twin.arm_contacts())


def test_both_cameras_render_headless_and_see_the_arm_move(arm):
    twin = Twin(arm)
    with CameraRig(twin.model, arm.cameras, 64, 48) as rig:
        before = rig.render(twin.data)
        assert set(before) == {"head", "wrist"}
        for image in before.values():
            assert image.shape == (48, 64, 3) and image.dtype == np.uint8
            assert image.std() > 5  # a scene, not a blank buffer
        assert not np.array_equal(before["head"], before["wrist"])
        moved = arm.home + np.array([0.6, 0, 0, 0, 0, 0])
        twin.command(moved, 1.0, 1.0)
        twin.step_to(1.5)
        after = rig.render(twin.data)
    assert np.abs(after["head"].astype(int) - before["head"]).mean() > 0.5  # the arm moved in the head view
    assert np.abs(after["wrist"].astype(int) - before["wrist"]).mean() > 2  # the wrist view swung


def test_unknown_camera_lists_the_valid_ones(arm):
    twin = Twin(arm)
    with pytest.raises(ValueError, match="cameras are .*head.*wrist"):
        CameraRig(twin.model, ("left",), 32, 32)


def test_bad_twin_config_names_the_field():
    with pytest.raises(ConfigError, match="twin.physics_dt"):
        TwinConfig(physics_dt=0.05)


def test_a_finger_pad_on_an_object_is_a_grasp_and_an_arm_link_on_it_a_collision(arm):
    task = make_task("R1")
    twin = task.build_twin(arm, TwinConfig())
    task.reset(twin, 0)
    m, d = twin.model, twin.data
    bowl = m.jnt_qposadr[m.joint("bowl").id]
    d.qpos[bowl:bowl + 3] = d.geom_xpos[m.geom("finger_left_pad").id]  # the bowl in the left finger's pad
    mujoco.mj_forward(m, d)
    assert d.ncon > 0 and not twin.in_collision() and twin.arm_contacts() == []
    d.qpos[bowl:bowl + 3] = d.geom_xpos[m.geom("link4_housing").id]  # the bowl in the forearm
    mujoco.mj_forward(m, d)
    assert twin.in_collision() and ("link4_housing", "bowl_core") in twin.arm_contacts()
