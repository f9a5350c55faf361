"""Proxemic cost: the asymmetric Gaussian's orientation, spreads and rasterisation."""

from __future__ import annotations

import numpy as np
import pytest

from crowdplan.core import InvalidArgument
from crowdplan.costmaps import PersonalSpace, proxemic_cost, proxemic_layer
from crowdplan.maps.grid import OccupancyGrid


@pytest.mark.parametrize("heading", [0.0, np.pi / 2, -2.5, np.pi])
def test_front_reaches_farther_than_rear_and_side_in_every_direction(heading):
    e = np.array([np.cos(heading), np.sin(heading)])
    n = np.array([-e[1], e[0]])
    v = 1.0 * e  # front 2 m, side 4/3 m, rear 1 m
    pts = np.array([e, -e, n, -n])
    ahead, behind, left, right = proxemic_cost(pts, [[0, 0]], [v])
    np.testing.assert_allclose(
        [ahead, behind, left, right],
        np.exp(-0.5 / np.array([2.0, 1.0, 4 / 3, 4 / 3]) ** 2),
        rtol=1e-12,
    )


def test_front_spread_grows_with_speed_and_standing_people_are_isotropic():
    slow = proxemic_cost([[1.0, 0.0]], [[0, 0]], [[0.3, 0]])[0]
    fast = proxemic_cost([[1.0, 0.0]], [[0, 0]], [[1.5, 0]])[0]
    assert fast > slow
    still = proxemic_cost([[1, 0], [0, 1], [-1, 0], [0, -1]], [[0, 0]], [[0.0, 0.0]])
    np.testing.assert_allclose(still, still[0])
    assert still[0] == pytest.approx(np.exp(-0.5 / (2 / 3 * 0.5) ** 2))


def test_people_combine_by_maximum():
    pts = [[0.0, 0.0], [3.0, 0.0]]
    one = proxemic_cost(pts, [[0.5, 0.0]], [[0.0, 1.0]])
    two = proxemic_cost(pts, [[0.5, 0.0], [-0.5, 0.0]], [[0.0, 1.0], [0.0, 1.0]])
    np.testing.assert_allclose(two, one)  # symmetric pair: same max, not a sum
    assert proxemic_cost(pts, np.empty((0, 2)), np.empty((0, 2))).tolist() == [0.0, 0.0]


def test_layer_equals_point_queries_at_cell_centres_above_cutoff():
    grid = OccupancyGrid(np.zeros((60, 80), np.int8), resolution=0.1, origin=(-4.0, -3.0, 0.0))
    pos = np.array([[0.0, 0.0], [2.5, 1.0], [-3.9, 2.9]])
    vel = np.array([[1.0, 0.5], [0.0, 0.0], [-0.4, 0.2]])
    layer = proxemic_layer(grid, pos, vel, cutoff=1e-3)
    iy, ix = np.mgrid[0:60, 0:80]
    centres = grid.cell_to_world(np.column_stack([ix.ravel(), iy.ravel()]))
    direct = proxemic_cost(centres, pos, vel).reshape(grid.shape)
    np.testing.assert_allclose(layer, np.where(direct >= 1e-3, direct, 0.0), atol=1e-12)
    assert layer.max() <= 1.0


def test_bad_people_input():
    with pytest.raises(InvalidArgument, match="finite"):
        proxemic_cost([[0, 0]], [[np.nan, 0]], [[0, 0]])
    with pytest.raises(InvalidArgument, match="velocities"):
        proxemic_cost([[0, 0]], [[0, 0]], [[0, 0], [1, 1]])
    with pytest.raises(InvalidArgument, match="min_front"):
        PersonalSpace(min_front=0)
