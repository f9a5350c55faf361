"""Disc and footprint collision checks against independent geometry."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from crowdplan.core import InvalidArgument
from crowdplan.maps.collision import DiscChecker, FootprintChecker, obstacle_boxes
from crowdplan.maps.grid import OccupancyGrid
from tests.oracles import path_is_collision_free

WHEELCHAIR = np.array([[-0.35, -0.3], [0.45, -0.3], [0.55, 0.0], [0.45, 0.3], [-0.35, 0.3]])
L_SHAPE = np.array([[-0.3, -0.3], [0.4, -0.3], [0.4, -0.05], [0.0, -0.05], [0.0, 0.3], [-0.3, 0.3]])


def random_grid(seed: int, origin=(0.0, 0.0, 0.0), density=0.01) -> OccupancyGrid:
    rng = np.random.default_rng(seed)
    data = np.where(rng.random((60, 80)) < density, 100, 0).astype(np.int8)
    data[rng.random(data.shape) < density / 4] = -1
    return OccupancyGrid(data, resolution=0.1, origin=origin)


def random_poses(grid: OccupancyGrid, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    uv = rng.uniform([0, 0], [grid.width, grid.height], size=(n, 2))
    return np.column_stack([grid.grid_to_world(uv), rng.uniform(-np.pi, np.pi, n)])


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("radius", [0.0, 0.15, 0.3])
def test_disc_segments_agree_with_the_independent_oracle(seed, radius):
    grid = random_grid(seed, density=0.04 if radius == 0 else 0.01)
    checker = DiscChecker(grid, radius)
    rng = np.random.default_rng(seed)
    a = rng.uniform([0, 0], [8, 6], size=(300, 2))
    b = a + rng.normal(scale=0.6, size=a.shape)
    ours = checker.segments_free(a, b)
    exact = np.array([path_is_collision_free(grid, np.stack([p, q]), radius) for p, q in zip(a, b)])
    np.testing.assert_array_equal(ours, exact)
    assert 0.05 < ours.mean() < 0.95  # both outcomes are exercised


def test_disc_segment_never_skips_a_one_cell_wall():
    data = np.zeros((10, 100), np.int8)
    data[:, 50] = 100
    checker = DiscChecker(OccupancyGrid(data, resolution=0.05), radius=0.0)
    assert not checker.segments_free([[0.5, 0.25]], [[4.5, 0.26]])[0]
    assert checker.segments_free([[0.5, 0.25]], [[2.49, 0.26]])[0]
    assert not checker.path_free([[0.5, 0.25], [2.0, 0.25], [4.0, 0.25]])


@pytest.mark.parametrize("footprint", [WHEELCHAIR, L_SHAPE], ids=["convex", "non-convex"])
@pytest.mark.parametrize("origin", [(0.0, 0.0, 0.0), (3.0, -1.0, 0.7)], ids=["plain", "rotated"])
def test_fcl_and_shapely_backends_agree(footprint, origin):
    grid = random_grid(11, origin)
    poses = random_poses(grid, 1500, seed=5)
    fcl_free = FootprintChecker(grid, footprint, backend="fcl").poses_free(poses)
    shp_free = FootprintChecker(grid, footprint, backend="shapely").poses_free(poses)
    np.testing.assert_array_equal(fcl_free, shp_free)
    assert 0.02 < fcl_free.mean() < 0.98


def test_footprint_against_brute_force_polygon_test():
    grid = random_grid(2)
    poses = random_poses(grid, 300, seed=9)
    free = FootprintChecker(grid, WHEELCHAIR).poses_free(poses)
    iy, ix = np.nonzero(grid.obstacle_mask())
    cells = shapely.box(ix * 0.1, iy * 0.1, (ix + 1) * 0.1, (iy + 1) * 0.1)
    inside_map = shapely.box(0, 0, 8.0, 6.0)
    for pose, ok in zip(poses, free):
        c, s = np.cos(pose[2]), np.sin(pose[2])
        poly = shapely.Polygon(WHEELCHAIR @ np.array([[c, s], [-s, c]]) + pose[:2])
        expected = inside_map.contains(poly) and not shapely.intersects(cells, poly).any()
        assert ok == expected


def test_footprint_motion_catches_a_thin_wall_and_rotation():
    data = np.zeros((40, 40), np.int8)
    data[:, 20] = 100  # wall at x in [1.0, 1.05)
    grid = OccupancyGrid(data, 0.05)
    box = [[-0.2, -0.1], [0.2, -0.1], [0.2, 0.1], [-0.2, 0.1]]
    checker = FootprintChecker(grid, box)
    assert checker.poses_free([[0.5, 1.0, 0.0], [1.5, 1.0, 0.0]]).all()
    assert not checker.segments_free([[0.5, 1.0, 0.0]], [[1.5, 1.0, 0.0]])[0]
    # turning on the spot next to the wall sweeps the corners into it
    assert not checker.segments_free([[0.78, 1.0, np.pi / 2]], [[0.78, 1.0, 0.0]])[0]
    assert checker.segments_free([[0.7, 1.0, np.pi / 2]], [[0.7, 1.0, 0.0]])[0]


def test_obstacle_boxes_cover_exactly_the_mask():
    rng = np.random.default_rng(0)
    mask = rng.random((30, 40)) < 0.3
    covered = np.zeros_like(mask)
    for x0, y, x1 in obstacle_boxes(mask):
        assert not covered[y, x0:x1].any()
        covered[y, x0:x1] = True
    np.testing.assert_array_equal(covered, mask)


def test_bad_footprints_are_rejected():
    grid = random_grid(0)
    with pytest.raises(InvalidArgument, match="vertices"):
        FootprintChecker(grid, [[0, 0], [1, 0]])
    with pytest.raises(InvalidArgument, match="simple polygon"):
        FootprintChecker(grid, [[0, 0], [1, 1], [1, 0], [0, 1]])
    with pytest.raises(InvalidArgument, match="backend"):
        FootprintChecker(grid, WHEELCHAIR, backend="bullet")
