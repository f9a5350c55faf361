"""Laser scanners: exact ranges against an analytic room, discs, noise, mounting."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crowdplan.core import InvalidArgument
from crowdplan.maps.grid import OccupancyGrid
from crowdplan.sim.lidar import LaserConfig, LaserMount, LaserScanner, cast_rays

RES = 0.1


def _room(yaw: float = 0.0) -> OccupancyGrid:
    """Free square [0.1, 4.9]^2 inside one-cell walls, on a 5 m grid."""
    data = np.full((50, 50), 100, np.int8)
    data[1:49, 1:49] = 0
    return OccupancyGrid(data, RES, origin=(0.0, 0.0, yaw))


def _box_distance(o, ang, lo=0.1, hi=4.9):
    """Independent answer: distance to the inner walls of the square, per beam."""
    d = np.column_stack([np.cos(ang), np.sin(ang)])
    with np.errstate(divide="ignore"):
        tx = np.where(d[:, 0] > 0, (hi - o[0]) / d[:, 0], (lo - o[0]) / d[:, 0])
        ty = np.where(d[:, 1] > 0, (hi - o[1]) / d[:, 1], (lo - o[1]) / d[:, 1])
    return np.minimum(np.abs(tx), np.abs(ty))


def test_ranges_in_a_room_are_exact():
    o = np.array([1.234, 2.071])
    ang = np.linspace(-math.pi, math.pi, 997, endpoint=False)
    r = cast_rays(_room(), o, ang, 8.0)
    assert np.allclose(r, _box_distance(o, ang), atol=1e-9)


def test_rotated_grid():
    yaw = 0.4
    grid = _room(yaw)
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([2.2, 1.3])
    o = np.array([c * local[0] - s * local[1], s * local[0] + c * local[1]])
    ang = np.linspace(0, 2 * math.pi, 360, endpoint=False)
    r = cast_rays(grid, o, ang + yaw, 8.0)
    assert np.allclose(r, _box_distance(local, ang), atol=1e-9)


def test_max_range_inside_and_outside():
    o = np.array([0.5, 2.5])
    r = cast_rays(_room(), o, np.array([0.0, math.pi]), 3.0)
    assert math.isinf(r[0]) and r[1] == pytest.approx(0.4)
    assert cast_rays(_room(), [0.05, 2.5], np.array([0.0]), 8.0)[0] == 0.0  # inside a wall
    empty = OccupancyGrid(np.zeros((10, 10), np.int8), RES)
    assert np.isinf(cast_rays(empty, [0.5, 0.5], np.array([0.3]), 8.0)).all()


def test_people_discs():
    o = np.array([1.0, 1.0])
    people = np.array([[3.0, 1.0], [1.0, 1.9]])
    r = cast_rays(_room(), o, np.array([0.0, math.pi / 2, math.pi]), 8.0, people, [0.3, 0.4])
    assert r.tolist() == pytest.approx([1.7, 0.5, 0.9])
    # A beam grazing the disc at distance exactly r from its centre still touches.
    graze = cast_rays(_room(), [1.0, 1.3], np.array([0.0]), 8.0, [[3.0, 1.0]], [0.3])
    assert graze[0] == pytest.approx(2.0)
    inside = cast_rays(_room(), o, np.array([0.0]), 8.0, [[1.1, 1.0]], [0.3])
    assert inside[0] == 0.0


def test_scanner_geometry_and_mount():
    cfg = LaserConfig()
    assert len(cfg.angles) == 819
    assert cfg.angles[0] == pytest.approx(-math.radians(135))
    assert cfg.angles[-1] <= math.radians(135) + 1e-12
    scanner = LaserScanner(LaserMount(0.3, 0.2, math.pi / 2))
    pose = scanner.sensor_pose((1.0, 1.0, math.pi / 2))
    assert pose.tolist() == pytest.approx([0.8, 1.3, math.pi])
    scan = scanner.scan(_room(), (2.0, 2.0, 0.0))
    ranges, angles, sensor_pose = scan  # the navigator's triple
    expected = _box_distance(sensor_pose[:2], angles + sensor_pose[2])
    assert np.allclose(ranges, expected, atol=1e-9)


def test_noise_is_seeded():
    cfg = LaserConfig(noise_std=0.02)
    a = LaserScanner(LaserMount(0, 0, 0), cfg, seed=3).scan(_room(), (2.5, 2.5, 0.0)).ranges
    b = LaserScanner(LaserMount(0, 0, 0), cfg, seed=3).scan(_room(), (2.5, 2.5, 0.0)).ranges
    exact = LaserScanner(LaserMount(0, 0, 0)).scan(_room(), (2.5, 2.5, 0.0)).ranges
    assert np.array_equal(a, b)
    err = a - exact
    assert 0.015 < err.std() < 0.025 and abs(err.mean()) < 0.005


@pytest.mark.parametrize(
    "kwargs", [{"aperture": 0.0}, {"resolution": -1.0}, {"max_range": 0.0}, {"noise_std": -0.1}]
)
def test_bad_config(kwargs):
    with pytest.raises(InvalidArgument):
        LaserConfig(**kwargs)
