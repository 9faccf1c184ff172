"""Lookahead subsampling: every planned pose is checked within a stride of ticks, for a shifting or a still plan."""

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from safety.ahead import MotionAhead
from safety.config import CollisionConfig


def _ahead(checks):
    return MotionAhead(None, np.zeros(6), np.ones(6), CollisionConfig(lookahead_checks=checks))


@given(n=st.integers(1, 80), checks=st.integers(1, 10), start=st.integers(0, 1000))
def test_at_most_checks_plus_one_rows_and_always_the_last(n, checks, start):
    rows = _ahead(checks).rows(n, start)
    assert len(rows) <= checks + 1 and rows[-1] == n - 1 and rows == sorted(set(rows))
    assert all(0 <= r < n for r in rows)


@given(n=st.integers(2, 80), checks=st.integers(1, 10), start=st.integers(0, 1000))
def test_a_plan_shifting_one_row_per_tick_has_every_pose_checked_within_a_stride(n, checks, start):
    ahead = _ahead(checks)
    stride = max(1, math.ceil(n / checks))
    stride += 1 - stride % 2
    window = stride if n > checks else 1
    # Pose at absolute tick T is row T - k - 1 at tick k: look at the poses that stay in the horizon a full window.
    checked = {k + r + 1 for k in range(start, start + window) for r in ahead.rows(n, k)}
    for pose in range(start + window, start + n + 1):
        assert pose in checked, (pose, stride)


@given(n=st.integers(2, 80), checks=st.integers(1, 10), start=st.integers(0, 1000))
def test_a_plan_standing_still_is_covered_within_a_stride(n, checks, start):
    ahead = _ahead(checks)
    stride = max(1, math.ceil(n / checks))
    stride += 1 - stride % 2
    covered = set().union(*(ahead.rows(n, k) for k in range(start, start + stride)))
    assert covered == set(range(n))
