"""The teleop start-up guard: refuse while leader and follower differ, ramp in at a bounded rate, abort on a gap."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from safety.config import TeleopGuardConfig
from safety.events import SafetyState
from safety.teleop_guard import GuardedTeleop, TeleopGuard, TeleopPhase
from stack.description import arm_spec

DT = 0.008
HOME = arm_spec("nova5").home


def test_it_refuses_to_engage_while_a_joint_differs_too_much():
    guard = TeleopGuard(TeleopGuardConfig(engage_threshold=0.3), DT)
    leader = np.append(HOME + np.array([0, 0, 0.35, 0, 0, 0]), 1.0)
    step = guard.step(leader, HOME, 1.0)
    assert step.phase is TeleopPhase.WAITING and step.command is None
    assert "joint 3" in step.reason and "0.350 rad" in step.reason


@given(offset=st.lists(st.floats(-0.29, 0.29), min_size=6, max_size=6), grip=st.floats(0, 1))
def test_the_ramp_moves_from_the_follower_to_the_leader_at_a_bounded_rate(offset, grip):
    config = TeleopGuardConfig(engage_threshold=0.3, ramp_rate=0.5, gripper_ramp_rate=1.0)
    guard = TeleopGuard(config, DT)
    leader = np.append(HOME + np.array(offset), grip)
    commands = [np.append(HOME, 1.0)]
    for _ in range(200):
        step = guard.step(leader, HOME, 1.0)  # the follower stays put: within the abort gap, that is fine
        commands.append(step.command)
    steps = np.abs(np.diff(np.array(commands), axis=0))
    assert steps[:, :6].max() <= config.ramp_rate * DT + 1e-12
    assert steps[:, 6].max() <= config.gripper_ramp_rate * DT + 1e-12
    assert guard.phase is TeleopPhase.ENGAGED
    np.testing.assert_allclose(commands[-1], leader)


def test_once_engaged_the_command_is_the_leader_and_a_large_gap_aborts():
    guard = TeleopGuard(TeleopGuardConfig(abort_gap=0.5), DT)
    leader = np.append(HOME, 0.5)
    while guard.step(leader, HOME, 0.5).phase is not TeleopPhase.ENGAGED:
        pass
    moved = leader.copy()
    moved[0] += 0.2
    np.testing.assert_allclose(guard.step(moved, HOME, 0.5).command, moved)
    moved[0] += 0.4  # 0.6 rad ahead of the follower
    step = guard.step(moved, HOME, 0.5)
    assert step.phase is TeleopPhase.ABORTED and step.command is None and "disengaged" in step.reason
    assert guard.step(leader, HOME, 0.5).phase is TeleopPhase.ABORTED  # stays aborted...
    guard.rearm()
    assert guard.step(leader, HOME, 0.5).command is not None  # ...until re-armed (then it engages again)


def test_a_bad_leader_reading_aborts():
    guard = TeleopGuard(dt=DT)
    bad = np.append(HOME, np.nan)
    assert guard.step(bad, HOME, 1.0).phase is TeleopPhase.ABORTED


@pytest.mark.parametrize("offset, moves", [(0.6, False), (0.2, True)])
def test_through_the_supervisor_on_the_twin(make_rig, offset, moves):
    arm = arm_spec("nova5")
    rig = make_rig(arm)
    leader = np.append(arm.home + np.array([offset, 0, 0, 0, 0, 0]), 1.0)
    source = GuardedTeleop(lambda: leader, TeleopGuard(dt=DT))
    rig.loop(source).run(max_ticks=150)
    travelled = abs(rig.driver.received[-1].q[0] - arm.home[0])
    if moves:
        assert source.last.phase is TeleopPhase.ENGAGED and travelled == pytest.approx(offset, abs=1e-6)
    else:
        assert source.last.phase is TeleopPhase.WAITING and travelled < 1e-6
    assert rig.supervisor.state is SafetyState.NORMAL and rig.violations() == []
