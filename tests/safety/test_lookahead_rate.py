"""Lookahead decimation (safety.collision.lookahead_rate_hz): above the rate the rows are checked at that rate and
evenly (K // m a tick, at least one), the target and its stopping path on every tick, and a pose found near stays in
force until a whole cycle of m ticks finds none."""

import numpy as np
import pytest

from safety.ahead import MotionAhead
from safety.config import CollisionConfig
from safety.envelope import BREACH, NEAR


class _Envelope:
    """A stand-in envelope on joint 1 alone: above 0.5 rad a breach, above 0.3 near."""

    def check(self, q, gripper):
        return BREACH if q[0] > 0.5 else NEAR if q[0] > 0.3 else 0

    def margin(self, q, gripper):
        return 0.5 - q[0]

    def reason(self):
        return "joint 1 too far"


class _Still:
    """A stop plan that is already at rest at `q` (duration 0: only the target is checked)."""

    duration = 0.0

    def __init__(self, q):
        self.q = np.asarray(q, float)

    def position(self, t, out):
        out[:] = self.q


def _ahead(period, rate=125.0):
    config = CollisionConfig(lookahead_rate_hz=rate)
    return MotionAhead(_Envelope(), np.full(6, -3.0), np.full(6, 3.0), config, period)


@pytest.mark.parametrize("period,every,per_tick", [(0.008, 1, 4), (0.004, 2, 2), (0.002, 4, 1), (0.001, 8, 1),
                                                  (None, 1, 4)])
def test_the_rows_a_tick_are_the_checks_over_m_and_at_least_one(period, every, per_tick):
    ahead = _ahead(period)
    assert (ahead.every, ahead.per_tick) == (every, per_tick)


def test_a_breach_ahead_is_found_within_m_ticks_and_one_in_the_target_on_every_tick():
    ahead = _ahead(0.002)
    plan = np.zeros((10, 7))
    plan[-1, 0] = 0.8  # the last planned pose leaves the envelope
    found = [bool(ahead.check(_Still(np.zeros(6)), 1.0, plan, tick)) for tick in range(12)]
    assert all(sum(found[k:k + 4]) >= 1 for k in range(0, 12, 4)) and sum(found) < 12  # within every cycle of 4
    at_target = [ahead.check(_Still(np.r_[0.8, np.zeros(5)]), 1.0, None, tick) for tick in range(8)]
    assert all("target leaves the safety envelope" in words for words in at_target)


class _Counting(_Envelope):
    def __init__(self):
        self.poses = 0

    def check(self, q, gripper):
        self.poses += 1
        return super().check(q, gripper)


def test_at_500_hz_every_tick_checks_one_or_two_rows_not_five_on_every_fourth():
    envelope = _Counting()
    ahead = MotionAhead(envelope, np.full(6, -3.0), np.full(6, 3.0), CollisionConfig(), 0.002)
    plan = np.zeros((125, 7))
    per_tick = []
    for tick in range(400):
        envelope.poses = 0
        ahead.check(_Still(np.zeros(6)), 1.0, plan, tick)
        per_tick.append(envelope.poses - 1)  # after the target itself
    assert set(per_tick) <= {1, 2} and abs(np.mean(per_tick) - 5 / 4) < 0.05  # the rows of 125 Hz x 4, evenly


def test_at_the_lookahead_rate_every_tick_checks_the_plan():
    ahead = _ahead(0.008)
    plan = np.zeros((10, 7))
    plan[-1, 0] = 0.8
    assert all(ahead.check(_Still(np.zeros(6)), 1.0, plan, tick) for tick in range(8))


def test_near_ahead_stays_in_force_until_a_whole_cycle_finds_none():
    ahead = _ahead(0.002)
    plan = np.zeros((10, 7))
    plan[-1, 0] = 0.4  # near, not a breach: the last row, checked at each cycle's start
    near = []
    for tick in range(12):
        assert ahead.check(_Still(np.zeros(6)), 1.0, plan, tick) == ""
        near.append(ahead.near)
    assert all(near)
    plan[-1, 0] = 0.0  # the plan moved away at tick 12: clear at the end of that whole clean cycle (tick 15)
    near = []
    for tick in range(12, 20):
        ahead.check(_Still(np.zeros(6)), 1.0, plan, tick)
        near.append(ahead.near)
    assert near == [True] * 3 + [False] * 5
