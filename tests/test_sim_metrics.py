"""Metric definitions checked against independent geometry and hand-made runs."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from shapely.geometry import Point, box

from crowdplan.maps.grid import OccupancyGrid
from crowdplan.sim.metrics import (
    compute_metrics,
    disc_wall_distance,
    people_boundary_distances,
    point_p_velocities,
    swept_people_contacts,
)


def test_disc_wall_distance_matches_shapely():
    rng = np.random.default_rng(1)
    data = (rng.random((30, 30)) < 0.05).astype(np.int8) * 100
    grid = OccupancyGrid(data, 0.1, origin=(-1.0, 0.5, 0.0))
    iy, ix = np.nonzero(data)
    squares = shapely.union_all(
        [box(-1 + 0.1 * i, 0.5 + 0.1 * j, -0.9 + 0.1 * i, 0.6 + 0.1 * j) for i, j in zip(ix, iy)]
    )
    pts = rng.uniform([-0.5, 1.0], [1.5, 3.0], (200, 2))
    d = disc_wall_distance(grid, pts, reach=5.0)
    ref = np.array([squares.distance(Point(p)) for p in pts])
    assert np.allclose(d, ref, atol=1e-9)


def test_people_distances_disc_and_polygon():
    d = people_boundary_distances([[0, 0, 0]], [[[1.0, 0.0], [0.0, -2.0]]], [0.3, 0.2], 0.4)
    assert d.round(9).tolist() == [[0.3, 1.4]]
    square = [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]
    d = people_boundary_distances([[0, 0, np.pi / 4]], [[[1.5, 0.0]]], [0.3], 1.0, square)
    assert d[0, 0] == pytest.approx(1.5 - np.sqrt(0.5) - 0.3)


def test_swept_contact_catches_a_pass_through():
    robot = [[0.0, 0.0]] * 3
    # A person jumps from 2 m left to 2 m right of the robot between samples 1 and 2.
    people = [[[-2.0, 0.0]], [[-2.0, 0.0]], [[2.0, 0.0]]]
    hits = swept_people_contacts(robot, people, [0.3], 0.4)
    assert hits[:, 0].tolist() == [False, False, True]
    # Same motion 1 m to the side: no contact.
    side = [[[-2.0, 1.0]], [[-2.0, 1.0]], [[2.0, 1.0]]]
    assert not swept_people_contacts(robot, side, [0.3], 0.4).any()


def test_point_p_velocity():
    u = point_p_velocities([np.pi / 2], [0.5], [0.2], epsilon=0.5)
    assert u[0].tolist() == pytest.approx([-0.1, 0.5])


def _run(states, people=None, radii=(), **kw):
    states = np.asarray(states, float)
    n = len(states)
    q = np.zeros((n, 0, 2)) if people is None else np.asarray(people, float)
    k = np.arange(0, n, 10)
    executed = states[k, 3:5]
    args = dict(
        grid=OccupancyGrid(np.zeros((100, 100), np.int8), 0.1),
        t=0.02 * np.arange(n),
        states=states,
        people=q,
        people_radii=np.asarray(radii, float),
        robot_radius=0.4,
        start=states[0, :2],
        goal=states[-1, :2],
        outcome="success",
        goal_time=0.02 * (n - 1),
        control_t=0.2 * np.arange(len(k)),
        control_states=states[k],
        executed=executed,
        statuses=["tracking"] * len(k),
        solve_times=np.full(len(k), 0.01),
        half_planes=[None] * len(k),
        replans=1,
        planned_length=4.0,
    )
    args.update(kw)
    return compute_metrics(**args)


def test_straight_run_metrics():
    n = 201  # 4 s at 0.02 s, 0.5 m/s along y = 5
    x = 2.0 + 0.5 * 0.02 * np.arange(n)
    states = np.column_stack([x, np.full(n, 5.0), np.zeros(n), np.full(n, 0.5), np.zeros(n)])
    person = np.tile([[[3.0, 6.5]]], (n, 1, 1))  # 1.5 m beside the line at x = 3
    m = _run(states, person, [0.3])
    assert m["path_length"] == pytest.approx(2.0)
    assert m["path_length_ratio"] == pytest.approx(1.0)
    assert m["min_distance_to_people"] == pytest.approx(1.5 - 0.7)
    assert not m["wall_collision"] and m["people_collisions"] == 0
    # Centre-to-footprint distance < 1.2 m while |x - 3| < sqrt(1.6^2 - 1.5^2).
    inside = np.abs(x - 3.0) < np.sqrt((1.2 + 0.4) ** 2 - 1.5**2)
    assert m["personal_space_time"] == pytest.approx(inside.sum() * 0.02)
    assert m["peak_speed"] == pytest.approx(0.5)
    assert m["peak_acceleration"] == pytest.approx(0.5 / 0.2)  # from rest, one control step
    assert m["peak_p_delta"] == pytest.approx(0.5) and m["acceleration_violations"] == 1
    assert m["speed_violations"] == 0
    assert m["solve_time_median"] == pytest.approx(0.01) and m["solve_count"] == 21


def test_collisions_are_counted_per_contact():
    n = 50
    states = np.column_stack([np.full(n, 5.0), np.full(n, 5.0), np.zeros((n, 3))])
    y = np.concatenate([np.full(10, 7.0), np.full(10, 5.5), np.full(10, 7.0), np.full(20, 5.5)])
    people = np.column_stack([np.full(n, 5.0), y])[:, None, :]
    m = _run(states, people, [0.3])
    assert m["people_collisions"] == 2
    assert m["first_collision_time"] == pytest.approx(0.02 * 10, abs=0.021)
    data = np.zeros((100, 100), np.int8)
    data[50, 52] = 100  # a cell square 0.2 m from the centre
    m = _run(states, grid=OccupancyGrid(data, 0.1))
    assert m["wall_collision"] and m["min_wall_clearance"] == 0.0
    assert m["wall_collision_time"] == pytest.approx(n * 0.02)


def test_half_plane_violation():
    n = 21
    states = np.column_stack([np.linspace(0, 1, n), np.zeros((n, 4))])
    planes = (np.array([[1.0, 0.0]]), np.array([0.9]))  # P must stay at x <= 0.9
    m = _run(states, half_planes=[planes, planes, planes])
    # P = x + 0.5 at the control instants 0, 0.5, 1.0: the second and third break it.
    assert m["half_plane_violations"] == 2
    assert m["max_half_plane_violation"] == pytest.approx(0.6)
