"""Ceiling-camera crowd density and edge costs, on hand-made counts and brute force."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import example, given, settings
from hypothesis import strategies as st

from crowdplan.core import InvalidArgument
from crowdplan.costmaps import (
    Camera,
    CameraLayout,
    CrowdDensityMap,
    edge_costs,
    occupancy_probability,
)
from crowdplan.maps.grid import OccupancyGrid

GRID = OccupancyGrid(np.zeros((40, 60), np.int8), resolution=0.5)  # 30 m x 20 m
CELL_AREA = 0.25


def layout(**kwargs) -> CameraLayout:
    cams = [Camera.rectangle("west", 0, 0, 10, 10), Camera.rectangle("east", 5, 0, 20, 10)]
    return CameraLayout(GRID, cams, **kwargs)


def test_formula_and_clamp_by_hand():
    # camera of 100 m^2, cells of 0.25 m^2: 10 people -> 2.5 / 100; 400 or more -> 1
    np.testing.assert_allclose(
        occupancy_probability([0, 10, 399, 400, 1000], 100.0, 0.25),
        [0.0, 0.025, 0.9975, 1.0, 1.0],
    )


def test_window_average_fusion_and_prior():
    lay = layout(prior=0.05)
    density = CrowdDensityMap(lay, window=3)
    assert np.all(density.probabilities() == 0.05)  # nothing seen yet
    frames = [[10, 30], [20, 0], [30, 60], [1000, 15]]
    for f in frames:
        density.add_counts(f)
    assert density.n_frames == 3
    west = np.mean([min(n * CELL_AREA, 100) / 100 for n in (20, 30, 1000)])
    east = np.mean([min(n * CELL_AREA, 150) / 150 for n in (0, 60, 15)])
    p = density.probabilities()
    # cell centres: (2.25, 4.75) west only, (7.25, 4.75) both, (15.25, 4.75) east only
    assert p[9, 4] == pytest.approx(west)
    assert p[9, 14] == pytest.approx((west + east) / 2)
    assert p[9, 30] == pytest.approx(east)
    assert p[30, 30] == 0.05 and not lay.covered[30, 30]
    # the frame of 1000 people saturates: it is clamped before averaging
    assert west == pytest.approx((0.05 + 0.075 + 1.0) / 3)


def test_counting_people_from_positions():
    lay = layout()
    pts = [[1, 1], [7, 5], [7, 5], [19, 9], [25, 15], [10, 10]]  # (10, 10) on both edges
    assert lay.count(pts).tolist() == [4, 4]
    assert lay.count(np.empty((0, 2))).tolist() == [0, 0]  # an empty crowd counts zero
    density = CrowdDensityMap(lay, window=1)
    density.add_positions(np.empty((0, 2)))
    assert density.probabilities().max() == 0.0


def test_cells_belong_to_a_camera_by_their_centre():
    lay = CameraLayout(GRID, [Camera.rectangle("c", 0.2, 0.2, 1.3, 1.3)])
    # centres at 0.25, 0.75, 1.25 are inside; 1.75 is not
    assert lay.masks[0].sum() == 9


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: occupancy_probability([-1], 10.0, 0.25), ">= 0"),
        (lambda: CrowdDensityMap(layout()).add_counts([1, -2]), ">= 0"),
        (lambda: CrowdDensityMap(layout()).add_counts([1]), "expected 2 camera counts"),
        (lambda: CameraLayout(GRID, [Camera.rectangle("roof", 25, 15, 35, 25)]), "roof"),
        (lambda: CameraLayout(GRID, []), "at least one camera"),
        (lambda: layout().count([[1.0, np.nan]]), "finite"),
        (lambda: CrowdDensityMap(layout(), window=0), "window"),
        (lambda: layout(prior=1.5), "prior"),
        (lambda: Camera("flat", [[0, 0], [1, 1], [2, 2]]), "flat"),
    ],
)
def test_bad_input_is_rejected_with_a_clear_message(make, message):
    with pytest.raises(InvalidArgument, match=message):
        make()


def brute_force(values, grid, a, b, n=20000):
    """Midpoint-rule line integral and the set of cells visited, by fine sampling."""
    t = (np.arange(n) + 0.5) / n
    pts = a + t[:, None] * (b - a)
    cells = grid.world_to_cell(pts)
    length = np.linalg.norm(b - a)
    integral = values[cells[:, 1], cells[:, 0]].sum() * length / n / grid.resolution
    visited = {tuple(c) for c in cells.tolist()}
    return integral, visited


#: GRID's cells as closed shapely boxes, row-major like ``values.ravel()``.
CELL_BOXES = shapely.box(
    *(np.stack(np.meshgrid(np.arange(60), np.arange(40)), -1).reshape(-1, 2) * 0.5).T,
    *(np.stack(np.meshgrid(np.arange(60), np.arange(40)), -1).reshape(-1, 2) * 0.5 + 0.5).T,
)
point = st.tuples(st.floats(0.01, 29.99), st.floats(0.01, 19.99))
lattice = st.tuples(st.integers(1, 59), st.integers(1, 39)).map(lambda c: (c[0] / 2, c[1] / 2))


@settings(max_examples=150, deadline=None)
@given(st.one_of(point, lattice), st.one_of(point, lattice))
@example((0.99999, 6.5), (14.5, 2.0))  # slivers 1e-6 m long near corners: sampling misses them
@example((0.5, 2.0), (11.0, 0.5))  # starts on a corner, away from its floor cell
@example((0.5, 0.5), (5.0, 3.5))  # exact corner crossings that rounding splits
def test_edge_costs_agree_with_fine_sampling(a, b):
    rng = np.random.default_rng(0)
    values = rng.random(GRID.shape)
    a, b = np.array(a), np.array(b)
    if np.linalg.norm(b - a) < 1e-3:
        return
    weighted = edge_costs(values, GRID, [a], [b])[0]
    summed = edge_costs(values, GRID, [a], [b], form="sum")[0]
    integral, visited = brute_force(values, GRID, a, b)
    n_cells = len(visited)
    # each of the n_cells - 1 boundary crossings misplaces at most one sample of
    # length L / n (in cells: L / n / h), times the largest value (1)
    tol = (n_cells + 1) * np.linalg.norm(b - a) / 20000 / GRID.resolution
    assert weighted == pytest.approx(integral, abs=tol)
    # The plain sum counts every cell crossed over a positive length once. Sampling
    # sees a subset of those cells (it misses slivers shorter than one sample, e.g.
    # where the segment passes 1e-5 m from a cell corner); the closed cells that
    # shapely finds the segment crossing over a positive length are a superset
    # (a segment along a grid line crosses both neighbours), once the cells holding
    # the end points are added (they always count, by the floor rule of
    # ``world_to_cell``, even when the segment leaves a corner away from them).
    sampled_sum = sum(values[c[1], c[0]] for c in visited)
    crossed = shapely.length(shapely.intersection(shapely.LineString([a, b]), CELL_BOXES)) > 0
    ends = GRID.world_to_cell(np.array([a, b]))
    crossed[ends[:, 1] * GRID.shape[1] + ends[:, 0]] = True
    assert summed >= sampled_sum - 1e-9
    assert summed <= values.ravel()[crossed].sum() + 1e-9


def test_forms_on_axis_and_diagonal_edges():
    ones = np.ones(GRID.shape)
    # a 5 m edge along x from a cell boundary: 10 whole cells of 0.5 m
    assert edge_costs(ones, GRID, [[1.0, 1.25]], [[6.0, 1.25]], form="sum")[0] == 10
    assert edge_costs(ones, GRID, [[1.0, 1.25]], [[6.0, 1.25]])[0] == pytest.approx(10)
    # the diagonal through cell corners: 10 cells either way, length sqrt(2) * 10 cells
    assert edge_costs(ones, GRID, [[1.0, 1.0]], [[6.0, 6.0]], form="sum")[0] == 10
    diagonal = edge_costs(ones, GRID, [[1.0, 1.0]], [[6.0, 6.0]])[0]
    assert diagonal == pytest.approx(10 * np.sqrt(2))
    assert edge_costs(ones, GRID, [[1.0, 1.0]], [[40.0, 1.0]])[0] == np.inf
    with pytest.raises(InvalidArgument, match="form"):
        edge_costs(ones, GRID, [[1.0, 1.0]], [[2.0, 2.0]], form="max")
