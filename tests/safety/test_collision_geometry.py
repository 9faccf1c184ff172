"""Self- and table collision on the description's geometry: the pair set, and Pinocchio/coal against MuJoCo."""

import mujoco
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from safety.config import CollisionConfig, SafetyConfig, WorkspaceConfig
from safety.envelope import BREACH, CLEAR, NEAR, Envelope
from sim.scene import load_scene
from stack.description import arm_spec


@pytest.fixture(scope="module", params=["nova5", "nova2"])
def envelope(request):
    arm = arm_spec(request.param)
    return Envelope(arm, SafetyConfig().for_arm(arm.name))


def test_pairs_that_cannot_collide_are_left_out(envelope):
    names = {frozenset((p.first, p.second)) for p in envelope.collision.pairs}
    assert frozenset(("link2_housing", "link2_segment")) not in names  # one body
    assert frozenset(("link3_segment", "link4_housing")) not in names  # parent and child
    assert frozenset(("link3_housing", "link5_housing")) not in names  # the MJCF's <exclude>
    assert frozenset(("finger_left_pad", "finger_right_pad")) not in names  # the MJCF's <exclude>
    assert frozenset(("base", "link2_housing")) not in names  # no motion changes their distance
    assert frozenset(("link2_segment", "gripper_body")) in names  # the forearm can fold the gripper onto it
    assert frozenset(("finger_left_pad", "table")) in names


def test_a_pair_close_by_construction_keeps_half_its_home_clearance(envelope):
    pair = next(p for p in envelope.collision.pairs if {p.first, p.second} == {"base", "link2_segment"})
    assert 0 < pair.threshold < 0.02
    assert envelope.margin(envelope.arm.home, 1.0) > 0


@given(q=st.lists(st.floats(-3.1, 3.1), min_size=6, max_size=6), gripper=st.floats(0, 1))
def test_pinocchio_and_mujoco_agree_on_every_self_pair_distance(envelope, q, gripper):
    arm = envelope.arm
    model = load_scene(arm)
    data = mujoco.MjData(model)
    for name, value in zip(arm.joint_names, q):
        data.qpos[model.joint(name).qposadr[0]] = value
    for name in arm.gripper_joints:
        data.qpos[model.joint(name).qposadr[0]] = gripper * arm.finger_travel
    mujoco.mj_kinematics(model, data)
    ours = envelope.collision.distances(np.array(q), gripper)
    for pair, distance in zip(envelope.collision.pairs, ours):
        if "table" in (pair.first, pair.second):
            continue  # the twin's table is a finite box, ours the plane it lies in
        theirs = mujoco.mj_geomDistance(model, data, model.geom(pair.first).id, model.geom(pair.second).id, 10.0,
                                        None)
        if theirs > 0:
            assert distance == pytest.approx(theirs, abs=2e-5), (pair, q)
        else:  # penetration depths are each engine's own estimate: agree on the sign
            assert distance < 1e-5, (pair, q)


def test_a_folded_arm_breaches_with_the_pair_named(envelope):
    q = envelope.arm.home.copy()
    q[2], q[3] = -2.7, -1.0  # elbow folded, wrist turned back onto the upper arm
    assert envelope.margin(q, 1.0) < 0
    assert envelope.reason().startswith("link2_housing and link5_segment") and "m apart (need 0.020 m)" in \
        envelope.reason()


def test_the_table_height_comes_from_the_config_not_the_scene():
    arm = arm_spec("nova5")
    raised = Envelope(arm, SafetyConfig(collision=CollisionConfig(table_z=0.35)).for_arm(arm.name))
    assert raised.margin(arm.home, 1.0) < 0  # the TCP is 0.30 m up: a table at 0.35 m is in the gripper
    assert "table" in raised.reason()


def test_leaving_the_workspace_box_is_a_breach_naming_the_point_and_bound():
    arm = arm_spec("nova5")
    envelope = Envelope(arm, SafetyConfig(workspace=WorkspaceConfig(y=(-0.8, 0.3))).for_arm(arm.name))
    q = arm.home.copy()
    q[0] = 1.6  # yaw the TCP to +y, beyond the 0.3 m bound
    assert envelope.margin(q, 1.0) < 0
    assert envelope.reason().startswith("wrist at y = ") and "y high bound 0.300 m" in envelope.reason()
    assert envelope.margin(arm.home, 1.0) > 0


@given(q=st.lists(st.floats(-3.1, 3.1), min_size=6, max_size=6), gripper=st.floats(0, 1))
def test_the_fast_per_tick_check_agrees_with_the_exact_distances(envelope, q, gripper):
    q = np.array(q)
    found = envelope.check(q, gripper)
    margin = envelope.margin(q, gripper)
    band = envelope.config.reduced_speed_band
    if abs(margin) < 1e-6 or abs(envelope.boundary - band) < 1e-6:
        return  # on a threshold: either answer is right
    expected = BREACH if margin < 0 else NEAR if envelope.boundary < band else CLEAR
    assert found == expected, (found, margin, envelope.boundary)
