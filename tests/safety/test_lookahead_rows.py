"""Lookahead subsampling: every planned pose is checked within a stride of ticks, for a shifting or a still plan, at\nthe Nova's rate and decimated (CAN's 500 Hz, 1 kHz)."""

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from safety.ahead import MotionAhead
from safety.config import CollisionConfig


PERIODS = st.sampled_from([None, 0.004, 0.002, 0.001])  # None: the lookahead rate itself


def _ahead(checks, period=None):
    return MotionAhead(None, np.zeros(6), np.ones(6), CollisionConfig(lookahead_checks=checks), period)


def _stride(n, per_tick):
    stride = max(1, math.ceil(n / per_tick))
    return stride + (0 if stride % 2 else 1 if stride < n else -1)  # odd, and at most n


@given(n=st.integers(1, 80), checks=st.integers(1, 10), start=st.integers(0, 1000), period=PERIODS)
def test_at_most_checks_plus_one_rows_and_the_last_at_each_cycle_start(n, checks, start, period):
    ahead = _ahead(checks, period)
    rows = ahead.rows(n, start)
    assert 1 <= len(rows) <= ahead.per_tick + 1 and rows == sorted(set(rows)) and all(0 <= r < n for r in rows)
    assert ahead.per_tick == (checks if period is None else max(1, checks // ahead.every))
    if start % ahead.every == 0:
        assert rows[-1] == n - 1


@given(n=st.integers(2, 80), checks=st.integers(1, 10), start=st.integers(0, 1000), period=PERIODS)
def test_a_plan_shifting_one_row_per_tick_has_every_pose_checked_within_a_stride(n, checks, start, period):
    ahead = _ahead(checks, period)
    stride = _stride(n, ahead.per_tick)
    assert stride <= n  # a pose is n ticks in the horizon
    window = stride if n > ahead.per_tick else 1
    # Pose at absolute tick T is row T - k - 1 at tick k: look at the poses that stay in the horizon a full window.
    checked = {k + r + 1 for k in range(start, start + window) for r in ahead.rows(n, k)}
    for pose in range(start + window, start + n + 1):
        assert pose in checked, (pose, stride)


@given(n=st.integers(2, 80), checks=st.integers(1, 10), start=st.integers(0, 1000), period=PERIODS)
def test_a_plan_standing_still_is_covered_within_a_stride(n, checks, start, period):
    ahead = _ahead(checks, period)
    stride = _stride(n, ahead.per_tick)
    covered = set().union(*(ahead.rows(n, k) for k in range(start, start + stride)))
    assert covered == set(range(n))
