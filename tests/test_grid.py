"""OccupancyGrid semantics: frames, bounds, clearance and inflation against scipy."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from crowdplan.core import InvalidArgument
from crowdplan.maps.grid import OccupancyGrid


def test_world_to_cell_uses_floor_and_cell_to_world_the_centre():
    grid = OccupancyGrid(np.zeros((4, 6), np.int8), resolution=0.5, origin=(-1.0, 2.0, 0.0))
    xy = [[-1.0, 2.0], [-0.5, 2.49], [-1.0001, 2.0], [1.99, 3.99]]
    assert grid.world_to_cell(xy).tolist() == [[0, 0], [1, 0], [-1, 0], [5, 3]]
    assert grid.cell_to_world([[0, 0], [5, 3]]).tolist() == [[-0.75, 2.25], [1.75, 3.75]]
    assert grid.contains(xy).tolist() == [True, True, False, True]
    assert grid.bounds() == (-1.0, 2.0, 2.0, 4.0)


@settings(max_examples=100, deadline=None)
@given(
    st.floats(-10, 10),
    st.floats(-10, 10),
    st.floats(-np.pi, np.pi),
    st.integers(0, 9),
    st.integers(0, 6),
)
def test_rotated_origin_round_trips(ox, oy, yaw, ix, iy):
    grid = OccupancyGrid(np.zeros((7, 10), np.int8), resolution=0.2, origin=(ox, oy, yaw))
    centre = grid.cell_to_world([[ix, iy]])
    assert grid.world_to_cell(centre).tolist() == [[ix, iy]]
    # the centre of cell (0, 0) sits half a cell along the rotated axes from the origin
    c0 = grid.cell_to_world([[0, 0]])[0]
    expected = np.array([ox, oy]) + 0.1 * np.array(
        [np.cos(yaw) - np.sin(yaw), np.sin(yaw) + np.cos(yaw)]
    )
    np.testing.assert_allclose(c0, expected, atol=1e-12)


def test_data_is_copied_and_read_only():
    data = np.zeros((3, 3), np.int8)
    grid = OccupancyGrid(data, 1.0)
    data[0, 0] = 100
    assert grid.data[0, 0] == 0
    with pytest.raises(ValueError):
        grid.data[0, 0] = 100


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"data": np.zeros((3, 3)), "resolution": 0.0}, "resolution"),
        ({"data": np.zeros((3, 3)), "resolution": float("nan")}, "resolution"),
        ({"data": np.zeros((0, 3)), "resolution": 1.0}, "non-empty"),
        ({"data": np.zeros((3, 3)), "resolution": 1.0, "origin": (0, 0)}, "origin"),
    ],
)
def test_bad_grids_are_rejected(kwargs, message):
    with pytest.raises(InvalidArgument, match=message):
        OccupancyGrid(**kwargs)


def random_grid(seed: int, shape=(40, 50), p=0.1, unknown_p=0.05) -> OccupancyGrid:
    rng = np.random.default_rng(seed)
    data = np.where(rng.random(shape) < p, 100, 0).astype(np.int8)
    data[rng.random(shape) < unknown_p] = -1
    return OccupancyGrid(data, resolution=0.05)


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("unknown", ["occupied", "free"])
def test_clearance_equals_scipy_edt(seed, unknown):
    grid = random_grid(seed)
    obstacle = (grid.data >= 100) | ((grid.data < 0) if unknown == "occupied" else False)
    expected = ndimage.distance_transform_edt(np.pad(~obstacle, 1))[1:-1, 1:-1]
    np.testing.assert_allclose(grid.clearance_cells(unknown), expected, rtol=1e-6)
    expected_open = ndimage.distance_transform_edt(~obstacle)
    np.testing.assert_allclose(
        grid.clearance_cells(unknown, border_is_obstacle=False), expected_open, rtol=1e-6
    )


@pytest.mark.parametrize("radius", [0.0, 0.05, 0.1, 0.125, 0.2, 0.35])
def test_inflation_matches_brute_force_disc(radius):
    grid = random_grid(7, shape=(25, 30), p=0.03, unknown_p=0.0)
    blocked = grid.inflated_mask(radius, border_is_obstacle=False)
    obstacles = np.argwhere(grid.data >= 100)
    cells = np.argwhere(np.ones(grid.shape, bool))
    d = np.linalg.norm(cells[:, None, :] - obstacles[None, :, :], axis=2).min(axis=1)
    # exact distances such as 2 cells at r = 0.1 m are blocked (Nav2: d * res <= r)
    expected = (d * 0.05 <= radius + 1e-12).reshape(grid.shape)
    np.testing.assert_array_equal(blocked, expected)


def test_inflate_keeps_unknown_and_marks_inflated_cells():
    data = np.zeros((5, 5), np.int8)
    data[2, 2] = 100
    data[0, 0] = -1
    grid = OccupancyGrid(data, 1.0).inflate(1.0, unknown="free")
    assert grid.data[0, 0] == -1
    assert grid.data[2, 1] == grid.data[1, 2] == 100 and grid.data[1, 1] == 0


def test_is_free_handles_outside_unknown_and_radius():
    data = np.zeros((10, 10), np.int8)
    data[5, 5] = 100
    data[0, 9] = -1
    grid = OccupancyGrid(data, 0.1)
    pts = [[0.55, 0.55], [-0.01, 0.5], [0.95, 0.05], [0.55, 0.75], [0.35, 0.25]]
    assert grid.is_free(pts).tolist() == [False, False, False, True, True]
    assert grid.is_free(pts, unknown="free").tolist() == [False, False, True, True, True]
    assert grid.is_free(pts, radius=0.2).tolist() == [False, False, False, False, True]
    # the ring just outside the map is an obstacle: 2 cells from the top row's neighbour
    assert grid.is_free([[0.35, 0.75], [0.35, 0.85]], radius=0.2).tolist() == [True, False]
    with pytest.raises(InvalidArgument, match="radius"):
        grid.is_free(pts, radius=-1)
    with pytest.raises(InvalidArgument, match="policy"):
        grid.is_free(pts, unknown="maybe")


def test_counts_and_repr():
    data = np.array([[0, 100, -1], [50, 0, 0]], np.int8)
    grid = OccupancyGrid(data, 1.0, name="tiny")
    assert grid.counts() == {"free": 3, "occupied": 1, "unknown": 1, "intermediate": 1}
    assert "tiny: 3x2 cells" in repr(grid)


@pytest.mark.parametrize(
    ("data", "shown"),
    [
        (
            np.where(np.arange(40)[None, :].repeat(40, 0) == 20, 0.99, 0.0),
            "0.99 at (row 0, col 20)",
        ),
        (np.full((3, 3), np.nan), "nan at (row 0, col 0)"),
        (np.full((3, 3), 200, np.int16), "200 at"),  # int8 would read it as -56 (unknown)
        (np.full((3, 3), 300, np.int32), "300 at"),  # int8 would read it as 44 (a cost)
        (np.full((2, 2), -56, np.int8), "-56 at"),
    ],
)
def test_values_a_grid_cannot_represent_are_refused(data, shown):
    """A wall of 0.99 used to become free cells (an A* path went straight through it)."""
    with pytest.raises(InvalidArgument, match=r"0\.\.100 or -1") as info:
        OccupancyGrid(data, 0.1)
    assert shown in str(info.value)
    with pytest.raises(InvalidArgument, match="use 0 for free and 100 for occupied"):
        OccupancyGrid(np.zeros((3, 3), bool), 0.1)


def test_any_numeric_array_of_occupancy_values_is_taken_exactly():
    values = [[0, 100, -1], [50, 1, 99]]
    for dtype in (np.int8, np.int16, np.int32, np.int64, float):
        grid = OccupancyGrid(np.array(values, dtype=dtype), 0.1)
        assert grid.data.dtype == np.int8 and grid.data.tolist() == values
