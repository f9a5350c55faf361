"""The trackers' reference helpers (``crowdplan.tracking._goals``), against shapely."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point

from crowdplan.tracking._goals import along_polyline, next_waypoint, tangents


def _polyline(seed: int, n: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    pts = np.cumsum(rng.normal(scale=0.8, size=(n, 2)), axis=0)
    pts[rng.random(n) < 0.15] = pts[0]  # repeated points: zero-length segments
    return pts


@given(seed=st.integers(0, 10_000), n=st.integers(2, 9), step=st.floats(0.01, 0.5))
@settings(max_examples=150, deadline=None, derandomize=True, database=None)
def test_points_along_a_polyline_are_at_their_arc_length(seed, n, step):
    pts = _polyline(seed, n)
    refs, seg, at_end = along_polyline(pts, step, 15)
    length = float(np.hypot(*np.diff(pts, axis=0).T).sum())
    line = LineString(pts) if length > 0 else None
    for i, (q, k) in enumerate(zip(refs, seg, strict=True)):
        s = min(i * step, length)
        oracle = np.asarray(line.interpolate(s).coords[0]) if line else pts[0]
        np.testing.assert_allclose(q, oracle, atol=1e-9)
        assert 0 <= k <= n - 2
        on_seg = LineString(pts[k : k + 2]).distance(Point(q)) if length > 0 else 0.0
        assert on_seg <= 1e-9  # the reported segment holds the point
        assert at_end[i] == (i * step >= length - 1e-12)


@given(seed=st.integers(0, 10_000), n=st.integers(2, 9), j=st.integers(0, 8))
@settings(max_examples=150, deadline=None, derandomize=True, database=None)
def test_next_waypoint_follows_its_two_rules(seed, n, j):
    pos = _polyline(seed, n)
    rng = np.random.default_rng(seed + 1)
    p = pos[rng.integers(n)] + rng.normal(scale=0.5, size=2)
    tans = tangents(pos)
    last = n - 1
    j = min(j, last)
    k = next_waypoint(p, pos, tans, j, last)
    assert j <= k <= last
    # Rule 1 with shapely's distances: a jump only to the first nearest later segment
    # (among near-ties, which rounding decides: repeated points tie with their neighbours).
    d_now = LineString(pos[[max(j - 1, 0), j]]).distance(Point(p))
    d_later = np.array([LineString(pos[i : i + 2]).distance(Point(p)) for i in range(j, last)])
    starts = [j]
    if len(d_later) and d_later.min() < d_now - 1e-9 + 1e-12:
        near = np.flatnonzero(d_later <= d_later.min() + 1e-12)
        undecided = d_later.min() > d_now - 1e-9 - 1e-12  # at the jump threshold itself
        starts = [j + int(i) + 1 for i in near] + ([j] if undecided else [])
    # Rule 2: then past every waypoint P has passed, stopping at the first it has not.
    assert any(_rule_two_holds(p, pos, tans, start, k, last) for start in starts)


def _rule_two_holds(p, pos, tans, start, k, last) -> bool:
    passed = all((p - pos[i]) @ tans[i] >= -1e-12 for i in range(start, k))
    return k >= start and passed and (k == last or (p - pos[k]) @ tans[k] < 1e-12)
