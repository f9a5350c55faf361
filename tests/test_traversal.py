"""Segment traversal checked against shapely's exact geometry, cell by cell."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from crowdplan.core import InvalidArgument
from crowdplan.maps.traversal import (
    segment_integrals,
    segments_touch_mask,
    touched_cells,
    traversed_cells,
)

W, H = 8, 6
COLS, ROWS = np.meshgrid(np.arange(W), np.arange(H))
CELL_BOXES = shapely.box(COLS.ravel(), ROWS.ravel(), COLS.ravel() + 1, ROWS.ravel() + 1)
CELL_INDEX = np.column_stack([COLS.ravel(), ROWS.ravel()])

coord_u = st.floats(0.0, W, allow_nan=False)
coord_v = st.floats(0.0, H, allow_nan=False)
# Exact half-integers and integers hit cell centres, edges and corners on purpose.
lattice_u = st.integers(0, 2 * W).map(lambda k: k / 2)
lattice_v = st.integers(0, 2 * H).map(lambda k: k / 2)


def oracle_touched(a, b) -> set[tuple[int, int]]:
    line = shapely.LineString([a, b]) if tuple(a) != tuple(b) else shapely.Point(a)
    hit = shapely.intersects(CELL_BOXES, line)
    return {tuple(c) for c in CELL_INDEX[hit].tolist()}


def oracle_lengths(a, b) -> dict[tuple[int, int], float]:
    line = shapely.LineString([a, b])
    lengths = shapely.length(shapely.intersection(CELL_BOXES, line))
    return {tuple(c): float(x) for c, x in zip(CELL_INDEX.tolist(), lengths) if x > 1e-12}


def inside(cells: np.ndarray) -> set[tuple[int, int]]:
    keep = (cells[:, 0] >= 0) & (cells[:, 0] < W) & (cells[:, 1] >= 0) & (cells[:, 1] < H)
    return {tuple(c) for c in cells[keep].tolist()}


@settings(max_examples=300, deadline=None)
@given(coord_u, coord_v, coord_u, coord_v)
def test_touched_cells_equal_shapely_for_generic_segments(u0, v0, u1, v1):
    ours = inside(touched_cells([u0, v0], [u1, v1]))
    exact = oracle_touched((u0, v0), (u1, v1))
    # ours is widened by 1e-9 cells: it may only add cells that pass within 1e-9.
    assert exact <= ours
    line = shapely.LineString([(u0, v0), (u1, v1)]) if (u0, v0) != (u1, v1) else None
    for c in ours - exact:
        box = shapely.box(c[0], c[1], c[0] + 1, c[1] + 1)
        gap = box.distance(line) if line is not None else box.distance(shapely.Point(u0, v0))
        assert gap <= 1e-8


@settings(max_examples=300, deadline=None)
@given(lattice_u, lattice_v, lattice_u, lattice_v)
def test_touched_cells_superset_on_edges_and_corners(u0, v0, u1, v1):
    assert oracle_touched((u0, v0), (u1, v1)) <= inside(touched_cells([u0, v0], [u1, v1]))


def test_diagonal_through_a_corner_touches_both_side_cells():
    assert inside(touched_cells([0.5, 0.5], [1.5, 1.5])) == {(0, 0), (1, 0), (0, 1), (1, 1)}


@settings(max_examples=300, deadline=None)
@given(coord_u, coord_v, coord_u, coord_v)
def test_traversed_lengths_match_shapely(u0, v0, u1, v1):
    assume(np.hypot(u1 - u0, v1 - v0) > 1e-6)
    # shapely counts a segment lying on a grid line in both cells (see the test below),
    # and GEOS misplaces segments within rounding of one: leave those to that test
    # (within rounding: a draw at y = 5e-324 to y = 0 once put GEOS's length in the wrong row)
    assume(
        not (abs(u1 - u0) < 1e-9 and abs(u0 - round(u0)) < 1e-9)
        and not (abs(v1 - v0) < 1e-9 and abs(v0 - round(v0)) < 1e-9)
    )
    cells, lengths = traversed_cells([u0, v0], [u1, v1])
    ours: dict[tuple[int, int], float] = {}
    for c, x in zip(cells.tolist(), lengths.tolist()):
        ours[tuple(c)] = ours.get(tuple(c), 0.0) + x
    exact = oracle_lengths((u0, v0), (u1, v1))
    for c in set(ours) | set(exact):
        if 0 <= c[0] < W and 0 <= c[1] < H:
            assert ours.get(c, 0.0) == pytest.approx(exact.get(c, 0.0), abs=1e-9), c
    assert lengths.sum() == pytest.approx(np.hypot(u1 - u0, v1 - v0), rel=1e-12, abs=1e-12)


@settings(max_examples=200, deadline=None)
@given(lattice_u, lattice_v, lattice_u, lattice_v)
def test_traversed_cells_are_in_order_and_adjacent(u0, v0, u1, v1):
    cells, lengths = traversed_cells([u0, v0], [u1, v1])
    assert np.all(lengths >= 0)
    steps = np.abs(np.diff(cells, axis=0))
    assert np.all(steps.max(axis=1, initial=0) <= 1)  # corner crossings step diagonally


def test_segment_on_a_grid_line_belongs_to_the_cell_above_or_right():
    cells, lengths = traversed_cells([0.0, 1.0], [2.0, 1.0])
    assert cells.tolist() == [[0, 1], [1, 1]] and lengths.tolist() == [1.0, 1.0]
    cells, _ = traversed_cells([3.0, 2.0], [3.0, 0.5])
    assert cells.tolist() == [[3, 1], [3, 0]]


def test_segment_integrals_against_shapely_lengths():
    rng = np.random.default_rng(3)
    values = rng.random((H, W))
    a = rng.uniform(0, [W, H], size=(50, 2))
    b = rng.uniform(0, [W, H], size=(50, 2))
    got = segment_integrals(values, a, b)
    for i in range(50):
        exact = sum(values[c[1], c[0]] * x for c, x in oracle_lengths(a[i], b[i]).items())
        assert got[i] == pytest.approx(exact, rel=1e-9, abs=1e-12)


def test_segment_integrals_leaving_the_grid_are_infinite():
    assert segment_integrals(np.ones((2, 2)), [[0.5, 0.5]], [[3.5, 0.5]])[0] == np.inf


def test_touch_mask_blocks_outside_and_set_cells():
    mask = np.zeros((3, 3), bool)
    mask[1, 1] = True
    a = [[0.5, 0.5], [0.5, 0.5], [0.5, 0.5], [0.5, 0.5]]
    b = [[2.5, 0.5], [2.5, 2.5], [3.5, 0.5], [0.99, 0.99]]
    assert segments_touch_mask(mask, a, b).tolist() == [False, True, True, False]
    # the closed square of (1, 1) starts at u = 1: touching its corner counts
    assert segments_touch_mask(mask, [[0.5, 0.5]], [[1.0, 1.0]]).tolist() == [True]


def test_bad_segment_arrays_are_rejected():
    with pytest.raises(InvalidArgument, match="shape"):
        segments_touch_mask(np.zeros((2, 2), bool), [[0, 0]], [[1, 1], [2, 2]])
    with pytest.raises(InvalidArgument, match="finite"):
        segment_integrals(np.zeros((2, 2)), [[0, np.nan]], [[1, 1]])
