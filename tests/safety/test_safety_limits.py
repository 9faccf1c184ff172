"""Joint shaping (safety.limits) and the controlled stop (safety.stopping): properties over arbitrary inputs."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from safety.config import SafetyConfig
from safety.limits import MotionLimiter
from safety.stopping import StopPlan
from stack.description import arm_spec

ARM = arm_spec("nova5")
DT = 0.008
LOW, HIGH = ARM.q_min + 0.05, ARM.q_max - 0.05


def _limiter():
    return MotionLimiter(LOW, HIGH, ARM.v_max, ARM.a_max, ARM.a_max, ARM.j_max, DT)


def _run(limiter, targets, q0, scale=1.0):
    q, v, x, out = q0.copy(), np.zeros(6), q0.copy(), np.zeros(6)
    path, flags = [q0.copy()], []
    for target in targets:
        flags.append(limiter.shape(target, q, v, x, scale, out))
        v = (out - q) / DT
        q, x = out.copy(), np.asarray(target, dtype=float).copy()
        path.append(q)
    return np.array(path), flags


def _rates(path):
    """Per-tick velocity and acceleration of a path that starts at rest."""
    v = np.diff(path, axis=0) / DT
    return v, np.diff(np.vstack([np.zeros(6), v]), axis=0) / DT


@given(amplitude=st.floats(0.0, 0.4), frequency=st.floats(0.1, 0.6), phase=st.floats(0, 6.3))
def test_a_proposal_within_the_limits_passes_unchanged(amplitude, frequency, phase):
    t = np.arange(300) * DT
    w = 2 * np.pi * frequency
    amplitude = min(amplitude, 0.5 * ARM.a_max[0] / w**2)  # under half the acceleration (and velocity) limit
    wave = amplitude * (1 - np.cos(w * t))[:, None] * np.array([1, 0.5, 0.3, 1, -1, 0.7]) * np.cos(phase)
    targets = ARM.home + wave
    path, flags = _run(_limiter(), targets, ARM.home.copy())
    np.testing.assert_allclose(path[1:], targets, atol=1e-12)
    assert not any(flags)


@given(st.lists(st.lists(st.floats(-7, 7), min_size=6, max_size=6), min_size=1, max_size=40),
       st.floats(0.05, 1.0))
def test_any_stream_is_shaped_inside_position_velocity_and_acceleration_limits(raw, scale):
    targets = [np.array(r) for r in raw for _ in range(5)]  # each held for 5 ticks: jumps, then pursuit
    path, _ = _run(_limiter(), targets, ARM.home.copy(), scale)
    v, a = _rates(path)
    assert np.all(path >= LOW - 1e-12) and np.all(path <= HIGH + 1e-12)
    assert np.all(np.abs(v) <= ARM.v_max + 1e-9)
    assert np.all(np.abs(a) <= ARM.a_max + 1e-6)


@given(st.integers(0, 5), st.floats(-0.8, 0.8), st.floats(0.1, 1.0))
def test_the_controlled_stop_from_any_tick_of_a_pursuit_ends_near_the_proposal_not_far_past_it(joint, offset, scale):
    """The supervisor checks each target's jerk-limited stop, so closing a lag must not commit that stop far past the
    proposal (a proposal 2 cm above the table, a stop 3 cm past it: a protective stop on a good approach). Allowed:
    the velocity hump a^2/2j of turning from accelerating to braking, carried over the braking lead (0.055 rad on the
    Nova 5; closing at full deceleration without the lead overshot by 0.4 rad). One joint: the stop is
    time-synchronised, so with several moving a nearly-arrived joint is stretched to the slowest one's stop."""
    target = ARM.home.copy()
    target[joint] += offset
    path, _ = _run(_limiter(), [target] * 300, ARM.home.copy(), scale)
    v, a = _rates(path)
    stop = StopPlan(6, ARM.v_max, ARM.a_max, ARM.j_max)
    a_max, j_max = ARM.a_max[joint], ARM.j_max[joint]
    hump = a_max**2 / (2 * j_max)
    allowance = hump * (DT + 2 * a_max / j_max) + hump**2 / (2 * a_max)
    pose = np.zeros(6)
    for q, v_k, a_k in zip(path[1:], v, a):
        stop.plan(q, v_k, a_k)
        along = np.array([stop.position(t, pose)[joint] for t in np.linspace(0, stop.duration, 20)])
        past = (along - target[joint]).max() if offset > 0 else (target[joint] - along).max()
        assert past <= allowance, (q[joint], v_k[joint], a_k[joint], past)


@given(st.lists(st.floats(-0.8, 0.8), min_size=6, max_size=6))
def test_a_jump_is_approached_without_overshoot_and_reached(offset):
    target = ARM.home + np.array(offset)  # inside the joint limits
    path, _ = _run(_limiter(), [target] * 400, ARM.home.copy())
    np.testing.assert_allclose(path[-1], target, atol=1e-9)
    travel = (path - ARM.home) * np.sign(target - ARM.home)
    assert np.all(np.diff(travel, axis=0) >= -1e-12)  # monotone: never past the target and back


def test_a_target_beyond_a_limit_brakes_to_rest_inside_it():
    q0 = ARM.home.copy()
    q0[5] = 5.0
    target = q0.copy()
    target[5] = 9.0
    path, _ = _run(_limiter(), [target] * 500, q0)
    # The braking bound leaves the jerk-limited stop its room, so the last millimetres are crept in.
    assert np.all(path[:, 5] <= HIGH[5]) and HIGH[5] - 1e-3 < path[-1, 5]
    assert abs(path[-1, 5] - path[-2, 5]) / DT < 1e-3


def test_the_speed_scale_caps_velocity_once_the_acceleration_allows():
    target = ARM.home + 2.0
    path, _ = _run(_limiter(), [target] * 100, ARM.home.copy(), scale=0.25)
    v = np.abs(np.diff(path, axis=0)).max(axis=1) / DT
    assert v.max() <= 0.25 * ARM.v_max[0] + 1e-9 and v.max() > 0.24 * ARM.v_max[0]


@given(v=st.lists(st.floats(-2.36, 2.36), min_size=6, max_size=6),
       a=st.lists(st.floats(-4.72, 4.72), min_size=6, max_size=6))
def test_a_controlled_stop_comes_to_rest_within_acceleration_and_jerk_limits(v, a):
    plan = StopPlan(6, ARM.v_max, ARM.a_max, ARM.j_max)
    q0 = ARM.home.copy()
    plan.plan(q0, np.array(v), np.array(a))
    samples = np.array([plan.position(t, np.zeros(6)) for t in np.arange(0, plan.duration + 0.05, 0.002)])
    vel = np.diff(samples, axis=0) / 0.002
    acc = np.diff(vel, axis=0) / 0.002
    assert np.abs(vel[-5:]).max() < 1e-9  # at rest at the end, and held there
    assert np.abs(acc).max() <= ARM.a_max[0] * 1.01 + 1e-6
    np.testing.assert_allclose(samples[-1], plan.end)
    assert np.all(samples >= plan.low - 1e-9) and np.all(samples <= plan.high + 1e-9)


@pytest.mark.parametrize("name", ["nova5", "nova2"])
def test_every_arm_s_checked_joint_range_contains_zero_where_ruckig_widens_the_stop_s_extremes(name):
    """Ruckig 0.19's position_extrema in its velocity interface take in a spurious 0 (a joint at -1.9 rad braking
    upwards reports a maximum of 0.0): the extremes are wide only towards 0, so the crossing check stays
    conservative, and never falsely trips, while 0 lies inside every joint's checked range."""
    arm = arm_spec(name)
    margin = SafetyConfig().for_arm(name).joints.position_margin
    assert np.all(arm.q_min + margin < 0) and np.all(arm.q_max - margin > 0)


def test_a_stop_from_rest_is_a_hold():
    plan = StopPlan(6, ARM.v_max, ARM.a_max, ARM.j_max)
    plan.plan(ARM.home, np.zeros(6), np.zeros(6))
    assert plan.duration == 0.0
    np.testing.assert_array_equal(plan.position(0.3, np.zeros(6)), ARM.home)
