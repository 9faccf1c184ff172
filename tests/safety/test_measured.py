"""Measured-state supervision (safety.measured) on the real loop + twin: implausible feedback and an arm that stops
following its commands end in a protective stop naming the cause; normal full-speed motion never trips it."""

import dataclasses

import numpy as np
import pytest

from safety.config import MeasuredConfig, SafetyConfig
from safety.events import SafetyState
from safety.measured import MeasuredMonitor
from sim.faults import Fault
from stack.core.errors import ConfigError, SafetyStop
from stack.core.state import RobotMode, RobotState
from stack.description import arm_spec

DT = 0.008
FAST = 2.0  # rad/s


def _stop_event(rig):
    stops = [e for e in rig.supervisor.events if e.kind in ("protective_stop", "estop")]
    assert stops, rig.supervisor.events
    return stops[0]


@pytest.mark.parametrize("kind, words", [
    ("nan", "not 6 finite numbers"),
    ("beyond_limits", "measured joint 2 at"),
    ("jump", "measured joint 1 jumped 0.5"),
    ("stamp_backwards", "timestamp went backwards by 42.000 ms"),  # 50 ms back, one 8 ms period on
])
def test_implausible_feedback_mid_motion_is_a_protective_stop(make_rig, moves, kind, words):
    rig = make_rig(arm_spec("nova5"), faults=(Fault(kind, 0.4),))
    rig.loop(moves([FAST, 0, 0, 0, 0, FAST], ticks=200)).run(max_ticks=200)
    event = _stop_event(rig)
    assert event.kind == "protective_stop" and words in event.reason, event.reason
    assert abs(event.tick - 0.4 / DT) <= 1  # the tick the sample arrived, not later
    assert rig.supervisor.state is SafetyState.PROTECTIVE_STOP
    # One event for a fault that persists (NaN every tick), not one per tick.
    assert sum(words in e.reason for e in rig.supervisor.events) == 1
    rig.settle()
    assert rig.at_rest() and rig.violations() == []


def test_an_arm_that_stops_following_is_stopped_naming_the_joint(make_rig, moves):
    rig = make_rig(arm_spec("nova5"), faults=(Fault("freeze", 0.4),))
    rig.loop(moves([FAST, 0, 0, 0, 0, 0.5], ticks=300)).run(max_ticks=300)
    event = _stop_event(rig)
    assert "joint 1 does not follow its command" in event.reason and "beyond the tracking bound" in event.reason
    bound = rig.supervisor.measured.bound[0]
    # The error passes the bound after bound / speed, then the window; it acts no later than that plus a tick or two.
    latest = 0.4 / DT + (bound / FAST + rig.supervisor.config.measured.tracking_window_s) / DT + 3
    assert 0.4 / DT < event.tick <= latest, (event.tick, latest)
    error = float(event.reason.split("= ")[1].split(" rad")[0])
    assert bound < error < bound + FAST * rig.supervisor.config.measured.tracking_window_s + 0.05  # named as it was


def test_an_arm_not_following_its_stop_is_an_estop(make_rig, moves):
    rig = make_rig(arm_spec("nova5"))

    def freeze_and_stop(tick, t):
        if tick == 100:  # at full speed: the operator stops, and the arm's drives give up at the same moment
            rig.driver.freeze_arm()
            rig.supervisor.protective_stop(tick, "operator")

    rig.loop(moves([2.3, 0, 0, 0, 0, 0], ticks=300, fail=freeze_and_stop)).run(max_ticks=300)
    assert rig.supervisor.state is SafetyState.ESTOP, rig.supervisor.events
    estop = [e for e in rig.supervisor.events if e.kind == "estop"][0]
    assert "joint 1 does not follow its command" in estop.reason and estop.tick > 100


def test_full_speed_motion_stays_well_inside_the_tracking_bound(make_rig, moves):
    rig = make_rig(arm_spec("nova5"))
    rig.loop(moves([2.3, 0, 0, 0, 0, -2.3], ticks=150)).run(max_ticks=150)
    assert rig.supervisor.state.moving_allowed, rig.supervisor.events
    monitor = rig.supervisor.measured
    assert monitor.worst_error.max() > 0.01  # it really moved and lagged
    assert np.all(monitor.worst_error < 0.6 * monitor.bound), monitor.worst_error


def _state(q, seq=1, stamp_ns=0, dq=None, device_ns=None):
    return RobotState(stamp_ns, seq, np.asarray(q, dtype=float), np.zeros(6) if dq is None else np.asarray(dq),
                      1.0, RobotMode.ENABLED, device_ns=device_ns)


def _nova5_monitor():
    arm = arm_spec("nova5")
    return arm, MeasuredMonitor(arm.q_min, arm.q_max, arm.v_max, DT)


def test_a_drained_backlog_is_judged_on_the_arms_clock_not_on_arrival():
    # A starved reader drains 34 packets at once: the newest arrived 8.2 ms after the last one checked, but the
    # controller measured it 272 ms later, and joint 1 moved 0.284 rad in between (1.04 rad/s: an ordinary move).
    arm, monitor = _nova5_monitor()
    q, moved = arm.home.copy(), arm.home + np.array([0.284, 0, 0, 0, 0, 0])
    assert monitor.check(_state(q, 1, 0, device_ns=0), None) == ""
    assert monitor.check(_state(moved, 35, 8_200_000, device_ns=272_000_000), None) == ""
    # The same two samples without the arm's clock are all the monitor can judge by arrival: a jump.
    _, blind = _nova5_monitor()
    blind.check(_state(q, 1, 0), None)
    assert "joint 1 jumped 0.284 rad in 8.2 ms" in blind.check(_state(moved, 35, 8_200_000), None)


def test_a_late_host_does_not_hide_a_jump_the_arm_never_made():
    # The host read late (270 ms by arrival) but the controller says one period passed: 0.5 rad in 8 ms is a glitch.
    arm, monitor = _nova5_monitor()
    monitor.check(_state(arm.home, 1, 0, device_ns=1_000_000_000), None)
    jumped = arm.home + np.array([0.5, 0, 0, 0, 0, 0])
    assert "joint 1 jumped 0.500 rad in 8.0 ms" in monitor.check(
        _state(jumped, 2, 270_000_000, device_ns=1_008_000_000), None)


def test_the_arms_clock_going_backwards_is_implausible():
    arm, monitor = _nova5_monitor()
    monitor.check(_state(arm.home, 1, 0, device_ns=5_000_000_000), None)
    problem = monitor.check(_state(arm.home, 2, 8_000_000, device_ns=4_000_000_000), None)
    assert "the arm's own clock went backwards by 1000.000 ms (seq 1 -> 2)" in problem
    assert monitor.tripped == problem


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_feedback_at_start_is_a_safety_stop_not_an_index_error(make_rig, bad):
    rig = make_rig(arm_spec("nova5"))
    q = rig.twin.joint_positions().copy()
    q[3] = bad
    with pytest.raises(SafetyStop, match="feedback no real arm gives.*not 6 finite numbers"):
        rig.supervisor.start(_state(q))
    with pytest.raises(SafetyStop, match="joint velocities are not 6 finite"):
        rig.supervisor.start(_state(rig.twin.joint_positions(), dq=[0, 0, np.nan, 0, 0, 0]))


def test_a_sample_beyond_the_limits_at_start_is_refused(make_rig):
    arm = arm_spec("nova5")
    rig = make_rig(arm)
    q = rig.twin.joint_positions().copy()
    q[2] = arm.q_max[2] + 0.06
    with pytest.raises(SafetyStop, match="measured joint 3 at .* beyond its limits"):
        rig.supervisor.start(_state(q))


def test_the_bound_is_derived_from_the_limits_and_the_lag():
    arm = arm_spec("nova2")
    config = MeasuredConfig(tracking_lag_s=0.2, tracking_margin=0.01, tracking_window_s=0.05)
    monitor = MeasuredMonitor(arm.q_min, arm.q_max, arm.v_max, DT, config)
    assert np.allclose(monitor.bound, 0.01 + 0.2 * arm.v_max) and monitor.window_ticks == 7
    # A single sample beyond the bound does not trip it; the window's worth does.
    q = arm.home.copy()
    assert monitor.check(_state(q, 1, 0), q) == ""
    far = q + np.array([0, 0, 0, 0, 0.6, 0])
    results = [monitor.check(_state(q, 2 + k, (k + 1) * 8_000_000), far) for k in range(7)]
    assert results[:6] == [""] * 6 and "joint 5 does not follow" in results[6]


@pytest.mark.parametrize("field, value", [("tracking_lag_s", float("inf")), ("tracking_lag_s", float("nan")),
                                          ("tracking_window_s", 0.0), ("limit_margin", -0.1),
                                          ("jump_speed_scale", 0.5)])
def test_measured_settings_are_checked(field, value):
    with pytest.raises(ConfigError, match=f"safety.measured.{field}"):
        SafetyConfig(measured=MeasuredConfig(**{field: value}))
