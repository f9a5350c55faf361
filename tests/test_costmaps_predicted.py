"""Predicted occupancy in (x, y, t) against the humans module's own per-time query."""

from __future__ import annotations

import numpy as np
import pytest

from crowdplan.core import InvalidArgument
from crowdplan.costmaps.predicted import PredictedOccupancy
from crowdplan.humans import LinearHumanModel, Pedestrians, occupancy_probability
from crowdplan.maps.grid import OccupancyGrid

CROWD = Pedestrians(
    ids=[1, 2, 3],
    positions=[[0.0, 0.0], [6.0, 1.0], [3.0, -2.0]],
    velocities=[[1.2, 0.0], [-1.0, 0.1], [0.0, 0.0]],
)


def test_matches_occupancy_probability_at_the_same_times():
    occ = PredictedOccupancy(CROWD, robot_radius=0.4, t0=5.0)
    rng = np.random.default_rng(0)
    pts = rng.uniform([-1, -3], [7, 3], size=(40, 2))
    times = rng.choice([0.5, 1.0, 2.5], size=40)
    got = occ.at(pts, 5.0 + times)
    for t in np.unique(times):
        pred = LinearHumanModel(speed="observed", noise="continuous").predict(CROWD, times=[t])
        ref = occupancy_probability(pred, pts[times == t], robot_radius=0.4)[0]
        np.testing.assert_allclose(got[times == t], ref, rtol=1e-12, atol=1e-15)


def test_layer_horizon_clamp_and_errors():
    occ = PredictedOccupancy(CROWD, robot_radius=0.4, horizon=3.0)
    grid = OccupancyGrid(np.zeros((20, 40), np.int8), 0.25, origin=(-2.0, -2.5, 0.0))
    layer = occ.layer(grid, 1.0)
    centre = grid.cell_to_world([[9, 10]])
    assert layer[10, 9] == pytest.approx(occ.at(centre, [1.0])[0])
    assert 0.0 <= layer.min() and layer.max() <= 1.0
    far = occ.at([[4.0, 0.0]] * 2, [3.0, 30.0])
    assert far[0] == far[1]  # beyond the horizon: the horizon's prediction
    with pytest.raises(InvalidArgument, match="before the observation"):
        occ.at([[0.0, 0.0]], [-1.0])
    with pytest.raises(InvalidArgument, match="2 points but 1 times"):
        occ.at([[0.0, 0.0], [1.0, 1.0]], [1.0])
    empty = PredictedOccupancy(Pedestrians.empty(), robot_radius=0.4)
    assert empty.at([[0.0, 0.0]], [1.0]).tolist() == [0.0]


def test_someone_walking_at_the_robot_is_likely_met_where_they_will_be():
    occ = PredictedOccupancy(CROWD, robot_radius=0.45)
    t = np.array([1.0, 2.0, 3.0])
    on_track = occ.at(np.column_stack([1.2 * t, np.zeros(3)]), t)
    off_track = occ.at(np.column_stack([1.2 * t, np.full(3, 2.5)]), t)
    assert np.all(on_track > 0.3) and np.all(off_track < on_track)
