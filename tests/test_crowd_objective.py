"""The fast crowd edge cost equals the exact traversal's (bit for bit over zero tiles)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from crowdplan.core import InvalidArgument
from crowdplan.costmaps.edge_kernels import CrowdEdgeCost, edge_cost, edge_cost_fast
from crowdplan.maps.traversal import (
    TILE,
    _first_after,
    _line_params,
    segment_integral_scalar,
    uniform_tiles,
)

RES = 0.05
H, W = 5 * TILE + 3, 6 * TILE + 5  # partial tiles at the far edges


def sparse_field(seed: int) -> np.ndarray:
    """Mostly zero, with a few blocks and single cells of cost, and a cost cell on the border."""
    rng = np.random.default_rng(seed)
    field = np.zeros((H, W))
    for _ in range(3):
        r, c = rng.integers(0, H - 5), rng.integers(0, W - 5)
        field[r : r + rng.integers(1, 6), c : c + rng.integers(1, 6)] = rng.uniform(0.1, 3.0)
    field[rng.integers(0, H), rng.integers(0, W)] = 1e-300  # tiny but not zero
    field[0, rng.integers(0, W)] = 2.0
    return field


def camera_field(seed: int) -> np.ndarray:
    """Piecewise constant on squares of 20 cells (a camera's square), some of them zero."""
    rng = np.random.default_rng(seed)
    blocks = np.where(rng.random((H // 20 + 1, W // 20 + 1)) < 0.3, 0.0, rng.random((5, 6)))
    return np.kron(blocks, np.ones((20, 20)))[:H, :W].copy()


FIELDS = (
    [sparse_field(s) for s in range(4)]
    + [np.zeros((H, W)), np.full((H, W), 0.5)]
    + [camera_field(s) for s in range(3)]
)
EXACT = {0, 1, 2, 3, 4}  # only zero tiles: the walk is the traversal bit for bit


def same_cost(k: int, got: float, expected: float) -> bool:
    if math.isinf(expected):
        return math.isinf(got)
    if k in EXACT:
        return got == expected
    return abs(got - expected) <= 1e-12 * max(1.0, abs(expected))


x_coord = st.floats(0.0, W * RES, allow_nan=False)
y_coord = st.floats(0.0, H * RES, allow_nan=False)
# Multiples of the resolution put end points on grid lines and corners on purpose.
x_line = st.integers(0, W).map(lambda k: k * RES)
y_line = st.integers(0, H).map(lambda k: k * RES)


def reference(field: np.ndarray, x0: float, y0: float, x1: float, y1: float) -> float:
    return edge_cost(field, x0, y0, x1, y1, 1.0 / RES, RES)


@settings(max_examples=400, deadline=None)
@given(
    st.sampled_from(range(len(FIELDS))),
    st.one_of(x_coord, x_line),
    st.one_of(y_coord, y_line),
    st.one_of(x_coord, x_line),
    st.one_of(y_coord, y_line),
)
@example(0, 0.05, 0.05, 2.95, 1.95)  # from the first interior cell to the last
@example(4, 0.05, 0.05, 2.9499999999999997, 1.9499999999999997)  # just inside the box limit
@example(4, 0.0, 0.0, 3.0, 2.0)  # corner to corner on the map's border: inf
def test_fast_cost_equals_traversal(k, x0, y0, x1, y1):
    field = FIELDS[k]
    cost = CrowdEdgeCost(field, RES)
    expected = reference(field, x0, y0, x1, y1)
    got = cost(x0, y0, x1, y1)
    assert same_cost(k, got, expected)
    # the dispatcher on the two arrays and the entry point on the packed one agree
    assert edge_cost_fast(cost.values, cost.tiles, x0, y0, x1, y1, 1.0 / RES, RES) == got


# Grid coordinates for the walk itself: generic values, and lattice values (cell
# edges, centres, tile lines) that make corner crossings and exact tile exits.
u_coord = st.floats(-2.0, W + 2.0, allow_nan=False)
v_coord = st.floats(-2.0, H + 2.0, allow_nan=False)
u_lattice = st.integers(-2, 2 * W + 2).map(lambda k: k / 2)
v_lattice = st.integers(-2, 2 * H + 2).map(lambda k: k / 2)


@settings(max_examples=600, deadline=None)
@given(
    st.sampled_from(range(len(FIELDS))),
    st.one_of(u_coord, u_lattice),
    st.one_of(v_coord, v_lattice),
    st.one_of(u_coord, u_lattice),
    st.one_of(v_coord, v_lattice),
)
@example(4, 17.0, 17.0, 31.0, 31.0)  # a tile's diagonal, corner to corner
@example(4, 32.0, 20.5, 16.0, 20.5)  # starts on a tile line, moving back into the tile
@example(4, 16.0, 16.0, 48.0, 48.0)  # through tile corners only
@example(4, 20.5, 20.5, 20.5, 20.5)  # a point
@example(0, -1.0, 20.5, 50.0, 20.5)  # starts outside the map: inf
def test_skipping_walk_equals_traversal(k, u0, v0, u1, v1):
    field = FIELDS[k]
    tiles = uniform_tiles(field)
    got = segment_integral_scalar(field, u0, v0, u1, v1, True, tiles)
    expected = segment_integral_scalar(field, u0, v0, u1, v1, True)
    assert same_cost(k, got, expected)


@settings(max_examples=400, deadline=None)
@given(
    st.one_of(u_coord, u_lattice),
    st.one_of(u_coord, u_lattice),
    st.integers(0, 400),
    st.one_of(st.floats(-0.5, 1.5, allow_nan=False), st.integers(0, 400)),
)
def test_first_after_equals_a_scan(p0, p1, start, when):
    t0, dt, n = _line_params(p0, p1)
    k = min(start, n)
    # a time between crossings, or exactly a crossing's own time
    t = when if isinstance(when, float) else (t0 + min(when, max(n - 1, 0)) * dt)
    scan = k
    while scan < n and t0 + scan * dt <= t:
        scan += 1
    assert _first_after(t0, dt, n, k, t) == scan


@pytest.mark.parametrize("k", range(len(FIELDS)))
def test_uniform_tiles_against_brute_force(k):
    field = FIELDS[k]
    tiles = uniform_tiles(field)
    assert tiles.shape == (-(-H // TILE), -(-W // TILE))
    for tr in range(tiles.shape[0]):
        for tc in range(tiles.shape[1]):
            r0, r1, c0, c1 = tr * TILE - 1, (tr + 1) * TILE + 1, tc * TILE - 1, (tc + 1) * TILE + 1
            inside = r0 >= 0 and c0 >= 0 and r1 <= H and c1 <= W
            block = field[max(r0, 0) : r1, max(c0, 0) : c1]
            if inside and (block == block[0, 0]).all():
                assert tiles[tr, tc] == block[0, 0]
            else:
                assert math.isnan(tiles[tr, tc])


def test_fields_exercise_every_kind_of_tile():
    kinds = set()
    for field in FIELDS:
        t = uniform_tiles(field)
        kinds |= {"none"} if np.isnan(t).any() else set()
        kinds |= {"zero"} if (t == 0).any() else set()
        kinds |= {"uniform"} if (t > 0).any() else set()
    assert kinds == {"none", "zero", "uniform"}


def test_walk_jumps_over_uniform_tiles():
    cost = CrowdEdgeCost(np.zeros((H, W)), RES)
    assert cost.tiles[2, 2] == 0.0  # cells 32..47, ring 31..48: all zero, inside
    # Poison a cell behind the table's back: the walk jumps over its tile ...
    cost.values[40, 40] = 100.0
    a, b = (33.5 * RES, 40.5 * RES), (46.5 * RES, 40.5 * RES)
    assert cost(*a, *b) == pytest.approx(13 * RES, abs=1e-12)
    # ... where the traversal sees it (one cell, 0.05 m, at 100 per metre)
    assert reference(cost.values, *a, *b) == pytest.approx(13 * RES + 100 * RES, abs=1e-9)


def test_cost_of_a_segment_through_a_cost_cell():
    field = np.zeros((H, W))
    field[30, 50] = 1.0
    # length 0.1 m, of which 0.05 m in the cell at 1 per metre
    assert CrowdEdgeCost(field, RES)(2.5, 1.525, 2.6, 1.525) == pytest.approx(0.15, abs=1e-12)


def test_nan_coordinates_do_not_index_the_table():
    cost = CrowdEdgeCost(np.zeros((H, W)), RES)
    # NaN fails the box test and goes to the traversal, whatever that returns for it
    got = cost(math.nan, 0.5, 1.0, 1.0)
    expected = reference(np.zeros((H, W)), math.nan, 0.5, 1.0, 1.0)
    assert (math.isnan(got) and math.isnan(expected)) or got == expected


@pytest.mark.parametrize(
    ("per_metre", "resolution", "field"),
    [
        (np.zeros(5), 0.05, "per_metre"),
        (np.zeros((2, 2)), 0.0, "resolution"),
        (np.zeros((2, 2)), math.nan, "resolution"),
    ],
)
def test_bad_input_names_the_field(per_metre, resolution, field):
    with pytest.raises(InvalidArgument, match=field):
        CrowdEdgeCost(per_metre, resolution)
