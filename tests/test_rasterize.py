"""rasterize_polygons against per-cell shapely predicates and hand-counted cells."""

from __future__ import annotations

import doctest
import math

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely.geometry import GeometryCollection, LineString, MultiPolygon, Point, Polygon, box

import crowdplan.maps.rasterize as rasterize_module
from crowdplan.core import InvalidArgument
from crowdplan.maps.grid import OccupancyGrid
from crowdplan.maps.rasterize import rasterize_polygons


# ------------------------------------------------------------------ oracles
def oracle_mask(grid: OccupancyGrid, geoms, rule: str) -> np.ndarray:
    """The documented rule, one cell at a time with shapely objects (slow, small grids)."""
    mask = np.zeros(grid.shape, bool)
    for iy in range(grid.height):
        for ix in range(grid.width):
            if rule == "centre":
                cell = Point(grid.cell_to_world([[ix, iy]])[0])
            else:
                corners = [[ix, iy], [ix + 1, iy], [ix + 1, iy + 1], [ix, iy + 1]]
                cell = Polygon(grid.grid_to_world(corners))
            mask[iy, ix] = any(g.intersects(cell) for g in geoms)
    return mask


def marked(grid: OccupancyGrid) -> np.ndarray:
    return grid.data == 100


# ------------------------------------------------------- known cell counts
def test_rectangle_on_the_lattice_centre_marks_exactly_the_covered_cells():
    grid = rasterize_polygons([box(1.0, 1.0, 2.0, 1.5)], bounds=(0, 0, 3, 3), resolution=0.25)
    expected = np.zeros((12, 12), bool)
    expected[4:6, 4:8] = True  # rows y in [1, 1.5), columns x in [1, 2)
    np.testing.assert_array_equal(marked(grid), expected)


def test_rectangle_on_the_lattice_touch_also_marks_cells_sharing_its_edges():
    grid = rasterize_polygons(
        [box(1.0, 1.0, 2.0, 1.5)], bounds=(0, 0, 3, 3), resolution=0.25, rule="touch"
    )
    expected = np.zeros((12, 12), bool)
    expected[3:7, 3:9] = True  # closed squares: the ring of neighbours touches
    np.testing.assert_array_equal(marked(grid), expected)


@pytest.mark.parametrize(
    ("rect", "centre_count", "touch_count"),
    [
        ((1.1, 1.1, 2.9, 1.9), 8, 8),  # inside cells 2..5 x 2..3 and reaching all centres
        ((0.9, 0.9, 2.1, 2.1), 4, 16),  # pokes 0.1 m into the neighbouring cells
        ((1.3, 1.3, 1.4, 1.4), 0, 1),  # smaller than a cell, misses every centre
    ],
)
def test_unaligned_rectangles_known_counts(rect, centre_count, touch_count):
    kw = dict(bounds=(0, 0, 4, 3), resolution=0.5)
    assert rasterize_polygons(box(*rect), **kw).counts()["occupied"] == centre_count
    assert rasterize_polygons(box(*rect), rule="touch", **kw).counts()["occupied"] == touch_count


def test_centre_on_the_boundary_counts_as_inside():
    # The square's corners and edges pass exactly through four cell centres.
    grid = rasterize_polygons(box(0.25, 0.25, 0.75, 0.75), bounds=(0, 0, 1.5, 1.5), resolution=0.5)
    assert sorted(map(tuple, np.argwhere(marked(grid)))) == [(0, 0), (0, 1), (1, 0), (1, 1)]


def test_polygon_with_a_hole_leaves_the_hole_free():
    ring = box(0, 0, 4, 4).difference(box(1, 1, 3, 3))
    grid = rasterize_polygons(ring, bounds=(0, 0, 4, 4), resolution=0.5)
    assert grid.counts()["occupied"] == 64 - 16
    assert not marked(grid)[2:6, 2:6].any()


def test_lines_and_points_touch_every_cell_they_meet():
    kw = dict(bounds=(0, 0, 3, 3), resolution=0.5, rule="touch")
    # a point on a grid corner touches four cells, one inside a cell touches one
    assert rasterize_polygons(Point(1.0, 1.0), **kw).counts()["occupied"] == 4
    assert rasterize_polygons(Point(1.2, 1.3), **kw).counts()["occupied"] == 1
    # a line along a grid line touches the rows on both sides
    along = rasterize_polygons(LineString([(0.2, 1.0), (2.8, 1.0)]), **kw)
    assert np.argwhere(marked(along))[:, 0].tolist().count(1) == 6
    assert along.counts()["occupied"] == 12
    # the diagonal of the square grid through its corners: 6 on it, 10 touching corners
    diag = rasterize_polygons(LineString([(0, 0), (3, 3)]), **kw)
    assert diag.counts()["occupied"] == 6 + 10


def test_line_under_centre_rule_marks_only_centres_on_it():
    kw = dict(bounds=(0, 0, 2, 1), resolution=0.5)
    on_centres = rasterize_polygons(LineString([(0, 0.25), (2, 0.25)]), **kw)
    assert np.argwhere(marked(on_centres)).tolist() == [[0, 0], [0, 1], [0, 2], [0, 3]]
    assert rasterize_polygons(LineString([(0, 0.3), (2, 0.3)]), **kw).counts()["occupied"] == 0


# ---------------------------------------------------- against the oracle
lattice = st.integers(-8, 40).map(lambda k: k / 8)  # exact binary values: degenerate cases
anywhere = st.floats(-1.0, 5.0, allow_nan=False, allow_infinity=False)


@st.composite
def star_polygons(draw, coord=lattice):
    """Star-shaped (hence simple, possibly non-convex) polygons around a centre."""
    cx, cy = draw(coord), draw(coord)
    n = draw(st.integers(3, 9))
    radii = draw(st.lists(st.floats(0.05, 2.5), min_size=n, max_size=n))
    angles = np.sort(draw(st.lists(st.floats(0, 2 * np.pi), min_size=n, max_size=n, unique=True)))
    shell = [(cx + r * np.cos(a), cy + r * np.sin(a)) for r, a in zip(radii, angles, strict=True)]
    poly = Polygon(shell)
    return poly if poly.is_valid and not poly.is_empty else Point(cx, cy).buffer(0.3)


@st.composite
def hulls(draw, coord=lattice):
    pts = draw(st.lists(st.tuples(coord, coord), min_size=1, max_size=7))
    return shapely.MultiPoint(pts).convex_hull  # polygon, segment or point


@st.composite
def holed(draw, coord=lattice):
    x, y = draw(coord), draw(coord)
    w, h = draw(st.integers(4, 24)) / 8, draw(st.integers(4, 24)) / 8
    return box(x, y, x + w, y + h).difference(box(x + w / 4, y + h / 4, x + w / 2, y + h / 2))


@st.composite
def lines(draw, coord=lattice):
    pts = draw(st.lists(st.tuples(coord, coord), min_size=2, max_size=5))
    return LineString(pts) if LineString(pts).length > 0 else Point(pts[0])


def geometries(coord):
    return st.lists(
        st.one_of(star_polygons(coord), hulls(coord), holed(coord)), min_size=1, max_size=4
    )


@st.composite
def grids(draw, rotated=False):
    res = draw(st.sampled_from([0.25, 0.5, 1.0, 0.3, 0.1]))
    w, h = draw(st.integers(1, 18)), draw(st.integers(1, 18))
    w, h = min(w, math.ceil(4 / res)), min(h, math.ceil(4 / res))
    ox, oy = draw(st.integers(-8, 8)) / 8, draw(st.integers(-8, 8)) / 8
    yaw = draw(st.floats(-np.pi, np.pi)) if rotated else 0.0
    return OccupancyGrid(np.zeros((h, w), np.int8), res, (ox, oy, yaw))


def rasterize_like(grid: OccupancyGrid, geoms, rule: str) -> OccupancyGrid:
    bounds = (*grid.origin[:2], *(np.array(grid.origin[:2]) + grid.size_m))
    out = rasterize_polygons(geoms, bounds=bounds, resolution=grid.resolution, rule=rule)
    assert out.shape == grid.shape and out.origin == grid.origin
    return out


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(grids(), geometries(lattice), st.sampled_from(["centre", "touch"]))
def test_matches_oracle_on_lattice_coordinates(grid, geoms, rule):
    np.testing.assert_array_equal(
        marked(rasterize_like(grid, geoms, rule)), oracle_mask(grid, geoms, rule)
    )


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(grids(), geometries(anywhere), st.sampled_from(["centre", "touch"]))
def test_matches_oracle_on_arbitrary_coordinates(grid, geoms, rule):
    np.testing.assert_array_equal(
        marked(rasterize_like(grid, geoms, rule)), oracle_mask(grid, geoms, rule)
    )


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(grids(), st.lists(st.one_of(lines(), lines(anywhere)), min_size=1, max_size=3))
def test_lines_match_oracle_under_both_rules(grid, geoms):
    for rule in ("centre", "touch"):
        np.testing.assert_array_equal(
            marked(rasterize_like(grid, geoms, rule)), oracle_mask(grid, geoms, rule)
        )


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(grids(rotated=True), geometries(anywhere), st.sampled_from(["centre", "touch"]))
def test_rotated_origin_matches_oracle(grid, geoms, rule):
    out = rasterize_polygons(
        geoms,
        bounds=grid.bounds(),
        origin=grid.origin,
        resolution=grid.resolution,
        rule=rule,
    )
    # the output lies on the probe grid's lattice and covers its cells
    shift = out.world_to_grid([grid.origin[:2]])[0]
    np.testing.assert_allclose(shift, np.round(shift), atol=1e-9)
    assert out.origin[2] == grid.origin[2]
    assert out.width >= grid.width + shift[0] - 1e-9 and out.height >= grid.height + shift[1] - 1e-9
    np.testing.assert_array_equal(marked(out), oracle_mask(out, geoms, rule))


def test_touch_is_a_superset_of_centre_and_covers_every_vertex():
    rng = np.random.default_rng(7)
    geoms = [Point(rng.uniform(1, 19, 2)).buffer(rng.uniform(0.1, 2)) for _ in range(30)]
    kw = dict(bounds=(0, 0, 20, 20), resolution=0.1)
    centre = marked(rasterize_polygons(geoms, **kw))
    touch = rasterize_polygons(geoms, rule="touch", **kw)
    assert np.all(touch.data[centre] == 100)
    vertices = shapely.get_coordinates(geoms)
    cells = touch.world_to_cell(vertices[touch.contains(vertices)])
    assert len(cells) > 1000
    assert np.all(marked(touch)[cells[:, 1], cells[:, 0]])


def test_many_polygons_on_a_large_grid_match_vectorised_oracles():
    """Hundreds of overlapping shapes, long diagonal walls and holes on 200 x 150 cells."""
    rng = np.random.default_rng(3)
    geoms = [Point(rng.uniform(0, 40, 2)).buffer(rng.uniform(0.1, 3)) for _ in range(150)]
    geoms += [box(x, y, x + w, y + h) for x, y, w, h in rng.uniform(0, 30, (100, 4)) / [1, 1, 3, 3]]
    geoms += [LineString(rng.uniform(-5, 45, (4, 2))).buffer(0.2) for _ in range(20)]
    geoms += [box(5, 5, 35, 25).difference(box(6, 6, 34, 24))]
    res, width, height = 0.2, 200, 150
    iy, ix = np.divmod(np.arange(width * height), width)
    grid = OccupancyGrid(np.zeros((height, width), np.int8), res)
    tree = shapely.STRtree(geoms)
    # centre: every cell centre against every geometry, via one STRtree query
    centres = shapely.points(grid.cell_to_world(np.stack([ix, iy], axis=1)))
    squares = shapely.box(ix * res, iy * res, (ix + 1) * res, (iy + 1) * res)
    for rule, cells in (("centre", centres), ("touch", squares)):
        expected = np.zeros(width * height, bool)
        expected[np.unique(tree.query(cells, predicate="intersects")[0])] = True
        out = rasterize_polygons(geoms, bounds=(0, 0, 40, 30), resolution=res, rule=rule)
        assert out.shape == (height, width)
        np.testing.assert_array_equal(marked(out).ravel(), expected, err_msg=rule)


# ---------------------------------------------------------- grid geometry
def test_default_bounds_are_the_geometry_bounds_and_sizes_round_up():
    grid = rasterize_polygons([box(1.0, 2.0, 2.0, 2.5), Point(3.05, 2.2)], resolution=0.5)
    assert grid.origin == (1.0, 2.0, 0.0)
    assert grid.shape == (1, 5)  # 2.05 m wide -> 5 cells, 0.5 m high -> 1 cell


def test_sizes_do_not_grow_from_float_rounding():
    grid = rasterize_polygons([], bounds=(0, 0, 40, 25), resolution=0.05)
    assert grid.shape == (500, 800)
    assert rasterize_polygons([], bounds=(0, 0, 0.7, 0.3), resolution=0.1).shape == (3, 7)


def test_geometry_outside_the_bounds_is_clipped():
    grid = rasterize_polygons([box(-5, -5, 1.0, 1.0)], bounds=(0, 0, 2, 2), resolution=0.5)
    assert grid.origin == (0.0, 0.0, 0.0) and grid.shape == (4, 4)
    assert marked(grid).sum() == 4 and marked(grid)[:2, :2].all()


def test_origin_inside_the_bounds_snaps_to_its_lattice():
    grid = rasterize_polygons(
        [box(-5, -5, 1.0, 1.0)], bounds=(0.6, 0.6, 2, 2), origin=(0.0, 0.0), resolution=0.5
    )
    assert grid.origin == (0.5, 0.5, 0.0) and grid.shape == (3, 3)
    assert np.argwhere(marked(grid)).tolist() == [[0, 0]]


def test_origin_after_the_bounds_moves_back_by_whole_cells():
    grid = rasterize_polygons([], bounds=(0.0, 0.2, 2.0, 2.0), origin=(1.1, 1.2), resolution=0.5)
    assert grid.origin == pytest.approx((-0.4, 0.2, 0.0))
    assert grid.shape == (4, 5)


def test_fill_background_and_name():
    grid = rasterize_polygons(
        box(0, 0, 1, 1), bounds=(0, 0, 2, 1), resolution=1.0, fill=-1, background=100, name="x"
    )
    assert grid.data.tolist() == [[-1, 100]] and grid.name == "x"


def test_collections_none_and_empty_geometries():
    geoms = [
        None,
        Polygon(),
        MultiPolygon([box(0, 0, 1, 1), box(2, 0, 3, 1)]),
        GeometryCollection([GeometryCollection([box(0, 2, 1, 3)]), Point(5, 5)]),
    ]
    grid = rasterize_polygons(geoms, bounds=(0, 0, 4, 4), resolution=1.0)
    assert grid.counts()["occupied"] == 3


def test_input_arrays_are_not_modified():
    geoms = np.array([box(0, 0, 1, 1)], dtype=object)
    rasterize_polygons(geoms, resolution=0.5)
    assert not shapely.is_prepared(geoms[0])


# ------------------------------------------------------------------ errors
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(polygons=box(0, 0, 1, 1), resolution=0.0), "resolution"),
        (dict(polygons=box(0, 0, 1, 1), resolution=float("nan")), "resolution"),
        (dict(polygons=box(0, 0, 1, 1), resolution=1, rule="all"), "rule"),
        (dict(polygons=box(0, 0, 1, 1), resolution=1, fill=101), "fill"),
        (dict(polygons=box(0, 0, 1, 1), resolution=1, background=-2), "background"),
        (dict(polygons=box(0, 0, 1, 1), resolution=1, bounds=(0, 0, -1, 1)), "bounds"),
        (dict(polygons=box(0, 0, 1, 1), resolution=1, bounds=(0, 0, 1)), "bounds"),
        (dict(polygons=box(0, 0, 1, 1), resolution=1, origin=(0, 0, 0, 0)), "origin"),
        (dict(polygons=[], resolution=1), "no geometry"),
        (dict(polygons=[box(0, 0, 1, 1), "box"], resolution=1), "not a shapely geometry"),
        (dict(polygons=42, resolution=1), "iterable"),
        (
            dict(polygons=Polygon([(0, 0), (1, 1), (1, 0), (0, 1)]), resolution=1),
            "make_valid",
        ),
    ],
)
def test_invalid_arguments(kwargs, match):
    with pytest.raises(InvalidArgument, match=match):
        rasterize_polygons(kwargs.pop("polygons"), **kwargs)


def test_docstring_examples_run():
    result = doctest.testmod(rasterize_module)
    assert result.attempted > 0 and result.failed == 0
