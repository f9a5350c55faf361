"""Laser scans to points, clusters to convex polygons, polygons to half-planes.

Geometry is checked with shapely, which none of the code under test uses.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, MultiPoint, Point, Polygon

from crowdplan.core import InvalidArgument
from crowdplan.tracking.obstacles import (
    convex_hull,
    douglas_peucker,
    extract_obstacles,
    half_planes,
    scan_to_points,
)


def _geom(poly: np.ndarray):
    if len(poly) == 1:
        return Point(poly[0])
    if len(poly) == 2:
        return LineString(poly)
    return Polygon(poly)


# -- scan_to_points -----------------------------------------------------------------------
def test_scan_to_points_drops_invalid_returns():
    ranges = np.array([1.0, np.inf, -np.inf, np.nan, 0.01, 8.5, 8.0, 2.0])
    angles = np.linspace(-0.5, 0.5, len(ranges))
    pts = scan_to_points(ranges, angles, (0.0, 0.0, 0.0))
    kept = [0, 6, 7]  # 0.01 < range_min, 8.5 > range_max; exactly 8.0 is kept
    expected = np.column_stack(
        (ranges[kept] * np.cos(angles[kept]), ranges[kept] * np.sin(angles[kept]))
    )
    np.testing.assert_allclose(pts, expected)


def test_scan_to_points_applies_the_sensor_pose():
    pts = scan_to_points([2.0], [math.pi / 2], (1.0, 2.0, math.pi / 2))
    np.testing.assert_allclose(pts, [[-1.0, 2.0]], atol=1e-12)


def test_scan_to_points_all_invalid_gives_empty():
    pts = scan_to_points([np.nan, np.inf], [0.0, 0.1], (0.0, 0.0, 0.0))
    assert pts.shape == (0, 2)
    assert extract_obstacles(pts) == []


@pytest.mark.parametrize(
    ("ranges", "angles", "pose", "match"),
    [
        ([1.0, 2.0], [0.0], (0, 0, 0), "same shape"),
        ([1.0], [np.nan], (0, 0, 0), "angles must be finite"),
        ([1.0], [0.0], (0, np.nan, 0), "sensor_pose"),
        ([1.0], [0.0], (0, 0), "sensor_pose"),
    ],
)
def test_scan_to_points_bad_input(ranges, angles, pose, match):
    with pytest.raises(InvalidArgument, match=match):
        scan_to_points(ranges, angles, pose)


# -- clustering, simplification, hull ---------------------------------------------------
FOV = math.radians(270)


def _scan_of(shapes, sensor=(0.0, 0.0, 0.0), n=811, fov=FOV):
    """Ray-cast a simulated 270-degree scan of shapely shapes (8 m range)."""
    angles = np.linspace(-fov / 2, fov / 2, n)
    ranges = np.full(n, np.inf)
    for i, a in enumerate(angles):
        ray = LineString([sensor[:2], (sensor[0] + 8 * math.cos(a + sensor[2]),
                                       sensor[1] + 8 * math.sin(a + sensor[2]))])  # fmt: skip
        for shp in shapes:
            hit = ray.intersection(shp.exterior)
            if not hit.is_empty:
                d = Point(sensor[:2]).distance(hit)
                ranges[i] = min(ranges[i], d)
    return ranges, angles


def test_extract_obstacles_separates_objects_and_drops_outliers():
    boxes = [shapely.box(2.0, -0.5, 2.6, 0.1), shapely.box(1.0, 1.5, 1.4, 1.9)]
    ranges, angles = _scan_of(boxes)
    pts = scan_to_points(ranges, angles, (0.0, 0.0, 0.0))
    pts = np.vstack((pts, [[-3.0, -3.0]]))  # a stray return
    polys = extract_obstacles(
        pts, cluster_distance=0.3, min_points=2, dp_tolerance=0.02, shape="hull"
    )
    assert len(polys) == 2
    for poly in polys:
        g = _geom(poly)
        assert any(g.distance(b) < 0.03 for b in boxes)  # on a box outline
        assert g.is_valid and g.convex_hull.equals(g)  # convex
        assert len(poly) < 3 or Polygon(poly).exterior.is_ccw


@given(
    seed=st.integers(0, 10_000),
    tol=st.floats(0.0, 0.2),
    gap=st.floats(0.1, 0.6),
)
@settings(max_examples=60, deadline=None, derandomize=True, database=None)
@pytest.mark.parametrize("shape", ["segments", "hull"])
def test_every_cluster_point_is_within_dp_tolerance_of_its_polygon(shape, seed, tol, gap):
    rng = np.random.default_rng(seed)
    pts = np.cumsum(rng.normal(scale=0.08, size=(rng.integers(1, 80), 2)), axis=0)
    polys = extract_obstacles(
        pts, cluster_distance=gap, min_points=1, dp_tolerance=tol, shape=shape
    )
    geoms = [_geom(p) for p in polys]
    for q in pts:  # every point belongs to some cluster (min_points=1)
        assert min(g.distance(Point(q)) for g in geoms) <= tol + 1e-9
    for p in polys:
        assert _geom(p).convex_hull.equals(_geom(p))


def test_douglas_peucker_is_an_independent_match_for_shapely_on_a_simple_line():
    t = np.linspace(0, 1, 50)
    line = np.column_stack((t, 0.2 * np.sin(6 * t)))
    ours = douglas_peucker(line, 0.01)
    dropped_dist = max(LineString(ours).distance(Point(q)) for q in line)
    assert dropped_dist <= 0.01 + 1e-12
    assert len(ours) < len(line)
    assert np.array_equal(ours[[0, -1]], line[[0, -1]])


def test_convex_hull_matches_shapely():
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(200, 2))
    ours = Polygon(convex_hull(pts))
    assert ours.equals(MultiPoint(pts).convex_hull)
    assert ours.exterior.is_ccw


def test_extract_obstacles_bad_input():
    with pytest.raises(InvalidArgument, match="finite"):
        extract_obstacles([[0.0, 0.0], [np.nan, 1.0]])
    with pytest.raises(InvalidArgument, match="shape"):
        extract_obstacles(np.zeros((3, 3)))
    with pytest.raises(InvalidArgument):
        extract_obstacles([[0.0, 0.0]], cluster_distance=0.0)


# -- half-planes ------------------------------------------------------------------------------
_coord = st.floats(-4.0, 4.0)


@given(
    seed=st.integers(0, 10_000),
    px=_coord, py=_coord,
    margin=st.floats(0.0, 1.0),
    flip=st.booleans(),
)  # fmt: skip
@settings(max_examples=150, deadline=None, derandomize=True, database=None)
def test_half_plane_contains_p_and_excludes_the_grown_polygon(seed, px, py, margin, flip):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-3, 3, 2) + rng.normal(size=(rng.integers(1, 8), 2)) * rng.uniform(0.05, 1)
    poly = convex_hull(pts)
    poly = poly[::-1] if flip else poly
    p = np.array([px, py])
    normals, offsets = half_planes([poly], p, margin)
    n, off = normals[0], offsets[0]
    assert np.linalg.norm(n) == pytest.approx(1.0)
    assert n @ p <= off + 1e-12  # P is admissible
    g = _geom(poly)
    d = g.distance(Point(p))  # independent distance
    if d > margin:
        assert off - n @ p == pytest.approx(d - margin, abs=1e-9)
        # The polygon grown by the margin is outside (boundary sampled by shapely).
        grown = g.buffer(margin, quad_segs=64)
        ring = np.asarray(grown.exterior.coords)
        assert np.all(ring @ n >= off - 1e-6)
        assert np.all(pts @ n >= off + margin - 1e-9)  # every point of the cluster outside
    elif d > 0:
        assert n @ p == pytest.approx(off)  # the line passes through P
        assert np.all(pts @ n >= off + d - 1e-9)
    else:
        assert n @ p == pytest.approx(off)


def test_half_planes_many_polygons_give_a_convex_region_containing_p():
    rng = np.random.default_rng(7)
    polys = []
    while len(polys) < 20:
        c = rng.uniform(-6, 6, 2)
        if np.hypot(*c) > 1.5:
            polys.append(convex_hull(c + rng.normal(scale=0.3, size=(6, 2))))
    p, margin = np.array([0.2, -0.1]), 0.4
    normals, offsets = half_planes(polys, p, margin)
    assert normals.shape == (20, 2) and offsets.shape == (20,)
    assert np.all(normals @ p < offsets)
    for poly, n, off in zip(polys, normals, offsets):
        assert np.all(poly @ n >= off + margin - 1e-9)


def test_half_plane_when_p_is_inside_the_polygon():
    square = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
    p = np.array([1.8, 1.0])  # nearest edge x = 2: P may only leave towards +x
    normals, offsets = half_planes([square], p, 0.3)
    np.testing.assert_allclose(normals[0], [-1.0, 0.0], atol=1e-12)
    assert offsets[0] == pytest.approx(-1.8)


def test_half_planes_point_and_segment_obstacles():
    normals, offsets = half_planes([[[3.0, 0.0]], [[0.0, 2.0], [1.0, 2.0]]], (0.0, 0.0), 0.5)
    np.testing.assert_allclose(normals, [[1.0, 0.0], [0.0, 1.0]], atol=1e-12)
    np.testing.assert_allclose(offsets, [2.5, 1.5])
    n, off = half_planes([[[0.0, 0.0]]], (0.0, 0.0), 0.5)  # P on a point obstacle
    assert n @ np.zeros(2) == pytest.approx(off)


def test_half_planes_empty_and_bad_input():
    n, off = half_planes([], (0.0, 0.0), 0.4)
    assert n.shape == (0, 2) and off.shape == (0,)
    with pytest.raises(InvalidArgument, match="margin"):
        half_planes([[[1.0, 1.0]]], (0.0, 0.0), -0.1)
    with pytest.raises(InvalidArgument, match="p must be"):
        half_planes([[[1.0, 1.0]]], (np.nan, 0.0), 0.1)


@pytest.mark.parametrize("shape", ["segments", "hull"])
def test_scan_pipeline_end_to_end_keeps_every_return_out(shape):
    """A real-looking scan: every valid return lies outside the admissible region."""
    boxes = [shapely.box(2.0, -0.5, 2.6, 0.1), shapely.box(-1.0, 1.5, 0.4, 1.9),
             Point(1.0, -2.0).buffer(0.3)]  # fmt: skip
    ranges, angles = _scan_of(boxes, sensor=(0.3, 0.0, 0.2))
    ranges[::37] = np.nan  # dropouts
    pts = scan_to_points(ranges, angles, (0.3, 0.0, 0.2))
    polys = extract_obstacles(
        pts, cluster_distance=0.3, min_points=2, dp_tolerance=0.05, shape=shape
    )
    p = np.array([0.5, 0.0])
    if shape == "hull":
        assert len(polys) == 3
    normals, offsets = half_planes(polys, p, margin=0.4)
    assert np.all(normals @ p < offsets)
    assert np.all(np.any(pts @ normals.T > offsets, axis=1))  # each return excluded


def test_corner_cluster_becomes_segments_that_leave_the_room_free():
    """The two walls of a room corner are one cluster; its hull would span the room."""
    t = np.linspace(0.0, 3.0, 61)
    corner = np.vstack((np.column_stack((t, np.zeros_like(t))),  # floor wall y = 0
                        np.column_stack((np.full(60, 3.0), t[1:]))))  # fmt: skip
    inside = np.array([2.0, 0.8])  # a free point of the room, 0.8 m from one wall
    hull = extract_obstacles(corner, shape="hull")
    assert len(hull) == 1 and Polygon(hull[0]).contains(Point(inside))  # the failure mode
    segs = extract_obstacles(corner)  # the default
    assert len(segs) == 2 and all(s.shape == (2, 2) for s in segs)
    for s in segs:
        assert LineString(s).distance(Point(inside)) >= 0.8 - 1e-9
    # Every return within the DP tolerance of a segment, so a margin >= it excludes them all.
    d = [min(LineString(s).distance(Point(q)) for s in segs) for q in corner]
    assert max(d) <= 0.05
    normals, offsets = half_planes(segs, inside, margin=0.4)
    assert np.all(normals @ inside < offsets)  # the chair's point is admissible
    assert np.all(np.any(corner @ normals.T > offsets, axis=1))


def test_packed_polygons_give_the_same_planes_as_the_list():
    from crowdplan.tracking.obstacles import pack_polygons, planes_unchecked

    rng = np.random.default_rng(2)
    polys = [rng.uniform(-3, 3, (k, 2)) for k in (1, 3, 4, 7)]
    p = np.array([0.2, -0.1])
    packed = pack_polygons(polys)
    assert len(packed) == 4 and packed.starts.tolist() == [0, 1, 4, 8, 15]
    for got, want in zip(planes_unchecked(packed, p, 0.3), planes_unchecked(polys, p, 0.3)):
        np.testing.assert_array_equal(got, want)
    empty = pack_polygons([])
    assert len(empty) == 0 and not empty
    n, o = planes_unchecked(empty, p, 0.3)
    assert n.shape == (0, 2) and o.shape == (0,)
