"""Lookahead decimation (safety.collision.lookahead_rate_hz): above the rate one check's rows are spread over m ticks
(each planned pose at the lookahead rate, the cost even per tick), the target and its stopping path are checked on
every tick, and a pose found near stays in force until a whole cycle finds none."""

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


@pytest.mark.parametrize("period,every", [(0.008, 1), (0.004, 2), (0.002, 4), (0.001, 8), (None, 1)])
def test_the_lookahead_runs_every_mth_tick(period, every):
    assert _ahead(period).every == every


def test_a_breach_ahead_is_found_within_m_ticks_and_one_in_the_target_on_every_tick():
    ahead = _ahead(0.002)
    plan = np.zeros((10, 7))
    plan[-1, 0] = 0.8  # the last planned pose leaves the envelope
    found = [bool(ahead.check(_Still(np.zeros(6)), 1.0, plan, tick)) for tick in range(12)]
    assert [sum(found[k:k + 4]) for k in range(0, 12, 4)] == [1, 1, 1]  # once in every cycle of m = 4 ticks
    at_target = [ahead.check(_Still(np.r_[0.8, np.zeros(5)]), 1.0, None, tick) for tick in range(8)]
    assert all("target leaves the safety envelope" in words for words in at_target)


class _Counting(_Envelope):
    def __init__(self):
        self.poses = []

    def check(self, q, gripper):
        self.poses.append(float(q[0]))
        return super().check(q, gripper)


def test_a_cycle_checks_one_checks_rows_spread_evenly_over_its_ticks():
    envelope = _Counting()
    ahead = MotionAhead(envelope, np.full(6, -3.0), np.full(6, 3.0), CollisionConfig(), 0.002)
    plan = np.zeros((40, 7))
    plan[:, 0] = np.arange(40) * 1e-3  # each row tells which it is
    per_tick = []
    for tick in range(8):
        envelope.poses.clear()
        ahead.check(_Still(np.zeros(6)), 1.0, plan, tick)
        per_tick.append([round(x * 1e3) for x in envelope.poses[1:]])  # after the target itself
    for cycle in range(2):
        spread = sorted(r for rows in per_tick[4 * cycle:4 * cycle + 4] for r in rows)
        assert spread == ahead.rows(40, cycle)  # the same rows as one check at the lookahead rate
    assert max(len(rows) for rows in per_tick) <= 2  # not 5 on one tick


def test_at_the_lookahead_rate_every_tick_checks_the_plan():
    ahead = _ahead(0.008)
    plan = np.zeros((10, 7))
    plan[-1, 0] = 0.8
    assert all(ahead.check(_Still(np.zeros(6)), 1.0, plan, tick) for tick in range(8))


def test_near_ahead_stays_in_force_until_a_whole_cycle_finds_none():
    ahead = _ahead(0.002)
    plan = np.zeros((10, 7))
    plan[-1, 0] = 0.4  # near, not a breach: the last row, checked on the cycle's last tick (phase 3)
    near = []
    for tick in range(12):
        assert ahead.check(_Still(np.zeros(6)), 1.0, plan, tick) == ""
        near.append(ahead.near)
    assert near == [False] * 3 + [True] * 9
    plan[-1, 0] = 0.0  # the plan moved away: clear once the next whole cycle has found nothing
    near = []
    for tick in range(12, 20):
        ahead.check(_Still(np.zeros(6)), 1.0, plan, tick)
        near.append(ahead.near)
    assert near == [True] * 3 + [False] * 5
