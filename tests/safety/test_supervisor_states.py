"""The supervisor's states: reduced speed, stops, e-stops, the acknowledged reset and its ramp-in, the events."""

import dataclasses

import numpy as np
import pytest

from safety.config import SafetyConfig, WorkspaceConfig
from safety.events import SafetyState
from stack.description import arm_spec
from stack.core.errors import SafetyStop
from stack.core.proposal import Proposal

DT = 0.008


def _tick(rig, proposal, tick):
    approved = rig.supervisor.command(proposal, rig.driver.read_state(), tick)
    rig.twin.step_to(rig.twin.time + DT)
    return approved


def _hold(rig, ticks, start):
    arm = rig.supervisor.arm
    for k in range(ticks):
        _tick(rig, Proposal(np.append(arm.home, 1.0)), start + k)
    return start + ticks


def test_command_before_start_and_a_start_outside_the_envelope_are_refused(make_rig):
    arm = arm_spec("nova5")
    rig = make_rig(arm)
    fresh = type(rig.supervisor)(arm, rig.driver, DT)
    with pytest.raises(SafetyStop, match="before start"):
        fresh.command(Proposal(np.append(arm.home, 1.0)), rig.driver.read_state(), 0)
    tight = type(rig.supervisor)(arm, rig.driver, DT, SafetyConfig(workspace=WorkspaceConfig(z=(0.4, 1.2))))
    with pytest.raises(SafetyStop, match=r"starts outside the safety envelope \(tcp at z = 0.30\d m"):
        tight.start(rig.driver.read_state())


def test_requested_reduced_speed_scales_the_velocity_limit_until_restored(make_rig, moves):
    arm = arm_spec("nova5")
    rig = make_rig(arm)
    rig.supervisor.reduce_speed(0, "operator in the cell")
    assert rig.supervisor.state is SafetyState.REDUCED_SPEED
    rig.loop(moves([2.0, 0, 0, 0, 0, 0], ticks=100)).run(max_ticks=100)
    speed = np.abs(np.diff([t.q[0] for t in rig.driver.received])) / DT
    assert speed.max() == pytest.approx(0.25 * arm.v_max[0], rel=1e-6)
    rig.supervisor.restore_speed(100, "operator left")
    assert rig.supervisor.state is SafetyState.NORMAL
    assert [(e.kind, e.from_state, e.to_state) for e in rig.supervisor.events if e.kind.endswith("speed")] == [
        ("reduced_speed", "normal", "reduced_speed"), ("normal_speed", "reduced_speed", "normal")]


def test_reduced_speed_near_the_boundary_ends_on_its_own_once_clear(make_rig):
    arm = arm_spec("nova5")
    rig = make_rig(arm, SafetyConfig(workspace=WorkspaceConfig(y=(-0.17, 0.65))))  # home TCP at y = -0.135
    tick = _hold(rig, 5, 0)
    assert rig.supervisor.state is SafetyState.REDUCED_SPEED and "at y = -0.135 m" in rig.supervisor.events[-1].reason
    away = arm.home.copy()
    away[0] = 0.4  # yaw the TCP towards +y, away from the bound
    for k in range(150):
        _tick(rig, Proposal(np.append(away, 1.0)), tick + k)
    assert rig.supervisor.state is SafetyState.NORMAL
    assert rig.supervisor.events[-1].kind == "normal_speed"


def _approach(rig, shoulder, wrist, seconds, hold_ticks=150):
    """Lower the open gripper towards the table from home along a smooth plan (shoulder and wrist pitch), then hold:
    the kind of reach a policy makes for a grasp. Returns the goal, the events other than limiting, and any contact."""
    arm = rig.supervisor.arm
    goal = arm.home.copy()
    goal[1], goal[3] = shoulder, wrist
    n, contacts = round(seconds / DT), []
    for k in range(n + hold_ticks):
        s = min(k / n, 1.0)
        _tick(rig, Proposal(np.append(arm.home + (goal - arm.home) * (1 - np.cos(np.pi * s)) / 2, 0.75)), k)
        contacts += rig.twin.arm_contacts()
    return goal, [(e.tick, e.kind, e.reason) for e in rig.supervisor.events if e.kind != "clamped"], contacts


def test_a_reach_whose_full_speed_stop_would_meet_the_table_slows_down_and_arrives(make_rig):
    # No reduced-speed band, so only the full-speed stopping path (which would come within 7 mm of the table, inside
    # the 10 mm clearance) slows the arm: it used to stop it. The goal leaves the fingers 56 mm above the table.
    rig = make_rig(arm_spec("nova5"), SafetyConfig(reduced_speed_band=0.0))
    goal, events, contacts = _approach(rig, -0.56, 0.75, 0.5)
    assert [kind for _, kind, _ in events] == ["reduced_speed", "normal_speed"]
    assert events[0][2].startswith("slowing down: at full speed the stopping path at ")
    assert "and table" in events[0][2] and rig.supervisor.state is SafetyState.NORMAL
    np.testing.assert_allclose(rig.driver.received[-1].q, goal, atol=1e-9)
    assert rig.violations() == [] and contacts == []


def test_a_reach_into_the_table_still_ends_in_a_protective_stop_clear_of_it(make_rig):
    rig = make_rig(arm_spec("nova5"), SafetyConfig(reduced_speed_band=0.0))
    _, events, contacts = _approach(rig, -0.72, 0.75, 0.5)  # the goal puts a finger pad 29 mm into the table
    assert [kind for _, kind, _ in events][-1] == "protective_stop" and "and table" in events[-1][2]
    assert rig.supervisor.state is SafetyState.PROTECTIVE_STOP
    assert rig.violations() == [] and contacts == []


def test_reduced_speed_ends_only_when_the_first_ticks_at_full_speed_stay_clear(make_rig):
    # Slowed near the table, the arm lags its plan; its short stopping path is clear for 0.25 s, but closing the lag
    # at full speed would bring the stopping path near again within two ticks (it did: normal, then reduced again).
    rig = make_rig(arm_spec("nova5"))
    goal, events, contacts = _approach(rig, -0.6, 0.75, 0.5)  # fingers 34 mm above the table at the goal
    transitions = [(tick, kind) for tick, kind, _ in events]
    assert transitions[0][1] == "reduced_speed" and "protective_stop" not in dict(transitions).values()
    for (tick, kind), (next_tick, next_kind) in zip(transitions, transitions[1:]):
        assert not (kind == "normal_speed" and next_kind == "reduced_speed" and next_tick - tick <= 5), transitions
    np.testing.assert_allclose(rig.driver.received[-1].q, goal, atol=1e-9)
    assert rig.violations() == [] and contacts == []


def test_reset_needs_a_name_waits_for_rest_and_for_the_cause_to_clear(make_rig, moves):
    arm = arm_spec("nova5")
    rig = make_rig(arm)
    loop = rig.loop(moves([2.0, 0, 0, 0, 0, 0], ticks=30))
    loop.run(max_ticks=30)
    rig.supervisor.estop(30, "test e-stop")
    with pytest.raises(SafetyStop, match="naming who"):
        rig.supervisor.reset(31, "  ")
    with pytest.raises(SafetyStop, match=r"still reports estop .*clear_fault\(\).*enable\(\)"):
        rig.supervisor.reset(31, "operator A")
    rig.driver.clear_fault()
    with pytest.raises(SafetyStop, match=r"driver is disabled; call driver.enable\(\) first"):
        rig.supervisor.reset(31, "operator A")
    rig.driver.enable()
    rig.settle(0.3)
    rig.supervisor.reset(31, "operator A")
    assert rig.supervisor.state is SafetyState.NORMAL
    event = rig.supervisor.events[-1]
    assert (event.kind, event.from_state, event.to_state) == ("reset", "estop", "normal")
    assert "acknowledged by operator A" in event.reason


def test_reset_during_a_controlled_stop_is_refused_until_at_rest(make_rig, moves):
    arm = arm_spec("nova5")
    rig = make_rig(arm)
    rig.loop(moves([2.0, 0, 0, 0, 0, 0], ticks=40)).run(max_ticks=40)
    rig.supervisor.protective_stop(40, "test stop")
    _tick(rig, Proposal(np.append(arm.home, 1.0)), 40)
    with pytest.raises(SafetyStop, match="still stopping"):
        rig.supervisor.reset(41, "operator A")
    tick = _hold(rig, 150, 41)
    rig.supervisor.reset(tick, "operator A")
    assert rig.supervisor.state is SafetyState.NORMAL


def test_after_a_reset_the_arm_ramps_in_from_the_measured_pose_without_a_jump(make_rig, moves):
    arm = arm_spec("nova5")
    rig = make_rig(arm)
    rig.loop(moves([2.0, 0, 0, 0, 0, 0], ticks=40)).run(max_ticks=40)
    rig.supervisor.estop(40, "test e-stop")  # the twin halts where its servo is: off the commanded path
    rig.settle(0.3)
    rig.driver.clear_fault()
    rig.driver.enable()
    rig.supervisor.reset(41, "operator A")
    measured = rig.driver.read_state().q
    sent_before = len(rig.driver.received)
    target = np.append(arm.home + 0.5, 1.0)  # the source's target is far from where the arm stopped
    for k in range(100):
        _tick(rig, Proposal(target), 41 + k)
    after = np.array([t.q for t in rig.driver.received[sent_before:]])
    assert np.abs(after[0] - measured).max() < arm.v_max[0] * DT * 0.05  # the first step is tiny
    assert rig.oracle.violations(rig.driver.received[sent_before:], measured) == []
    speed = np.abs(np.diff(after, axis=0)).max(axis=1) / DT
    ramp = round(rig.supervisor.config.stop.ramp_in_s / DT)
    assert np.all(speed[:ramp] <= arm.v_max[0] * (np.arange(ramp) + 2) / ramp + 1e-9)  # the ramp caps the speed


def test_a_software_estop_commands_the_driver_and_nothing_is_sent_while_latched(make_rig):
    arm = arm_spec("nova5")
    rig = make_rig(arm)
    _hold(rig, 3, 0)
    rig.supervisor.estop(3, "API call")
    assert rig.driver.read_state().mode.value == "estop"
    sent = len(rig.driver.received)
    held = _tick(rig, Proposal(np.append(arm.home + 0.2, 1.0)), 4)
    assert len(rig.driver.received) == sent and held is rig.supervisor.last_approved


def test_bad_lookahead_and_gripper_values_are_handled(make_rig):
    arm = arm_spec("nova5")
    rig = make_rig(arm)
    approved = _tick(rig, Proposal(np.append(arm.home, 1.7)), 0)
    assert approved.gripper == 1.0 and "gripper opening 1.700 outside [0, 1]" in rig.supervisor.events[-1].reason
    _tick(rig, Proposal(np.append(arm.home, 1.0), lookahead=np.full((3, 7), np.nan)), 1)
    assert rig.supervisor.state is SafetyState.PROTECTIVE_STOP
    assert "lookahead is not (n, 7) finite numbers" in rig.supervisor.events[-1].reason


def test_events_are_small_frozen_records_with_both_states_and_a_stamp(make_rig):
    arm = arm_spec("nova5")
    rig = make_rig(arm)
    _hold(rig, 3, 0)
    rig.supervisor.protective_stop(3, "because")
    event = rig.supervisor.events[-1]
    # Stamped with the robot time of the last state the supervisor saw (tick 2, at 16 ms of twin time).
    assert dataclasses.asdict(event) == {"stamp_ns": 16_000_000, "tick": 3, "kind": "protective_stop",
                                         "reason": "because", "from_state": "normal", "to_state": "protective_stop"}
    with pytest.raises(dataclasses.FrozenInstanceError):
        event.reason = "changed"
    assert event.describe() == "tick 3: protective_stop (normal -> protective_stop): because"
