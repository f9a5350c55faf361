"""Rasterise shapely geometry (obstacles drawn as polygons) into an occupancy grid.

Two rules decide which cells a geometry marks. Both are defined on the grid's
own cells, in the world frame, so they hold for a rotated origin too:

``"centre"``
    A cell is marked when its centre (``OccupancyGrid.cell_to_world``) lies
    inside the geometry or on its boundary (``shapely.intersects_xy``). This
    keeps areas unbiased: a polygon drawn on the cell lattice marks exactly the
    cells it covers. Lines and points mark only the cells whose centre lies
    exactly on them, so use ``"touch"`` for thin geometry.
``"touch"``
    A cell is marked when its closed square intersects the geometry
    (``shapely.intersects``). The square of cell ``(ix, iy)`` is the polygon
    whose corners are ``OccupancyGrid.grid_to_world`` of the grid points
    ``(ix, iy)``, ``(ix + 1, iy)``, ``(ix + 1, iy + 1)``, ``(ix, iy + 1)``.
    Conservative (no obstacle point is ever in an unmarked cell) and works for
    lines and points. Because squares are closed, a polygon edge lying exactly on
    a grid line also marks the cells on its other side.

Everything is vectorised and exact with respect to these rules. For each
geometry part, a numpy separating-axis prefilter finds the *band*: a superset of
the cells whose closed square meets the part's boundary. Only band cells are
decided by shapely (``intersects_xy`` on their centres, or ``intersects`` on
their squares). Every other cell's square lies wholly inside or wholly outside
the part, so its centre is at least half a cell from the boundary and an
even-odd scanline count over the rows of cell centres classifies it without
rounding trouble. Work is proportional to the boundary length plus the part's
bounding-box window; there is no Python loop over cells.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Literal

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry.base import BaseGeometry

from crowdplan.core import InvalidArgument
from crowdplan.maps.grid import FREE, OCCUPIED, OccupancyGrid

__all__ = ["RasterRule", "rasterize_polygons"]

RasterRule = Literal["centre", "touch"]

# Slack (in cells) when fitting whole cells to the bounds.
_SIZE_SLACK_CELLS = 1e-6
# Margin (in cells) of the numpy prefilters. They only pick candidates; the
# final decision is always shapely's, so the margin only has to exceed float
# rounding in the grid-frame transform.
_PREFILTER_MARGIN_CELLS = 1e-6
# Boundary segments are cut into pieces at most this many cells long, so that
# a long diagonal wall tests ~17 cells per piece instead of its whole
# bounding box (which grows with the square of its length).
_MAX_PIECE_CELLS = 16.0
# Cap on (segment, cell) candidate pairs held in memory at once.
_MAX_PAIRS_PER_BATCH = 4_000_000


def rasterize_polygons(
    polygons: BaseGeometry | Iterable[BaseGeometry | None],
    *,
    resolution: float,
    bounds: tuple[float, float, float, float] | None = None,
    origin: tuple[float, float] | tuple[float, float, float] | None = None,
    rule: RasterRule = "centre",
    fill: int = OCCUPIED,
    background: int = FREE,
    name: str = "",
) -> OccupancyGrid:
    """Rasterise shapely geometries into a new :class:`OccupancyGrid`.

    Parameters
    ----------
    polygons : shapely geometry or iterable of geometries
        Obstacles: (Multi)Polygons, and for ``rule="touch"`` also lines and
        points; collections are split into their parts. ``None`` and empty
        geometries are skipped. Coordinates are world metres.
    resolution : float
        Cell edge in metres, > 0.
    bounds : (xmin, ymin, xmax, ymax), optional
        World area the grid must cover; geometry outside it is clipped.
        Default: the bounds of all geometries.
    origin : (x, y) or (x, y, yaw), optional
        A pose on the cell lattice to use: the grid's cell edges run along and
        across its yaw, through this point. The returned grid is the smallest
        one on that lattice that covers ``bounds``, so its origin is this pose
        moved by whole cells (unchanged when it is at or before the lower-left
        corner of ``bounds`` and ``yaw == 0``). Pass an existing map's
        ``origin`` and ``bounds()`` to rasterise onto its cells. Default
        ``(xmin, ymin, 0)`` of ``bounds``.
    rule : {"centre", "touch"}
        Which cells a geometry marks (see the module docstring):
        ``"centre"``, the cell centre is inside or on the boundary;
        ``"touch"``, the closed cell square intersects the geometry.
    fill, background : int
        Values of marked and unmarked cells, each in -1..100.
    name : str
        Name of the returned grid.

    Returns
    -------
    OccupancyGrid
        With the default origin, ``ceil(width / resolution)`` by
        ``ceil(height / resolution)`` cells (at least one each).

    Raises
    ------
    InvalidArgument
        Non-geometry input, an invalid polygon (repair it with
        ``shapely.make_valid``), nothing to derive bounds from, or a bad
        resolution, bounds, origin, rule or value.

    Examples
    --------
    >>> from shapely.geometry import LineString, box
    >>> grid = rasterize_polygons([box(1.0, 0.5, 2.0, 1.0)], bounds=(0, 0, 3, 2),
    ...                           resolution=0.5)
    >>> grid.shape
    (4, 6)
    >>> grid.data[::-1]  # top row first, as the map image shows it
    array([[  0,   0,   0,   0,   0,   0],
           [  0,   0,   0,   0,   0,   0],
           [  0,   0, 100, 100,   0,   0],
           [  0,   0,   0,   0,   0,   0]], dtype=int8)
    >>> wall = LineString([(0.2, 0.2), (3.7, 0.2)])
    >>> rasterize_polygons(wall, bounds=(0, 0, 4, 3), resolution=0.5,
    ...                    rule="touch").counts()["occupied"]
    8
    """
    parts = _geometry_parts(polygons)
    resolution = _check_resolution(resolution)
    if rule not in ("centre", "touch"):
        raise InvalidArgument(f"rasterisation rule must be 'centre' or 'touch', got {rule!r}")
    fill = _check_value("fill", fill)
    background = _check_value("background", background)
    bounds = _resolve_bounds(bounds, parts)
    grid = _empty_grid(bounds, resolution, origin, background, name)

    data = np.array(grid.data, copy=True)
    for part in parts:
        cells = _part_cells(grid, part, rule)
        data[cells[:, 1], cells[:, 0]] = fill
    return grid.replace(data=data)


# ----------------------------------------------------------------- arguments
def _geometry_parts(polygons: object) -> list[BaseGeometry]:
    """The non-empty single-part geometries of the input, collections exploded."""
    items = [polygons] if isinstance(polygons, BaseGeometry) else polygons
    try:
        items = list(items)  # type: ignore[call-overload]
    except TypeError:
        raise InvalidArgument(
            f"polygons must be a shapely geometry or an iterable of them, "
            f"got {type(polygons).__name__}"
        ) from None
    bad = [g for g in items if g is not None and not isinstance(g, BaseGeometry)]
    if bad:
        raise InvalidArgument(f"not a shapely geometry: {bad[0]!r}")
    geoms = np.array([g for g in items if g is not None], dtype=object)
    parts = shapely.get_parts(geoms)
    # get_parts leaves nested collections as parts; explode until flat.
    while np.any(nested := shapely.get_type_id(parts) == 7):
        parts = np.concatenate([parts[~nested], shapely.get_parts(parts[nested])])
    parts = parts[~shapely.is_empty(parts)]
    # The even-odd interior fill and GEOS agree only on valid polygons.
    invalid = (shapely.get_type_id(parts) == 3) & ~shapely.is_valid(parts)
    if np.any(invalid):
        bad_part = parts[invalid][0]
        raise InvalidArgument(
            f"invalid polygon ({shapely.is_valid_reason(bad_part)}): {bad_part.wkt[:80]}; "
            "repair it first, e.g. with shapely.make_valid"
        )
    return list(parts)


def _check_resolution(resolution: float) -> float:
    res = float(resolution)
    if not math.isfinite(res) or res <= 0:
        raise InvalidArgument(f"resolution must be a positive number, got {resolution!r}")
    return res


def _check_value(what: str, value: int) -> int:
    if isinstance(value, bool) or int(value) != value or not -1 <= int(value) <= 100:
        raise InvalidArgument(f"{what} must be an occupancy value in -1..100, got {value!r}")
    return int(value)


def _resolve_bounds(
    bounds: tuple[float, float, float, float] | None, parts: list[BaseGeometry]
) -> tuple[float, float, float, float]:
    if bounds is None:
        if not parts:
            raise InvalidArgument("no geometry to rasterise and no bounds given")
        b = shapely.total_bounds(np.array(parts, dtype=object))
    else:
        b = np.asarray(bounds, dtype=float).ravel()
        if b.shape != (4,):
            raise InvalidArgument(f"bounds must be (xmin, ymin, xmax, ymax), got {bounds!r}")
    xmin, ymin, xmax, ymax = (float(v) for v in b)
    if not all(map(math.isfinite, (xmin, ymin, xmax, ymax))) or xmax < xmin or ymax < ymin:
        raise InvalidArgument(f"bounds must be finite with xmin <= xmax, ymin <= ymax: {bounds!r}")
    return (xmin, ymin, xmax, ymax)


def _empty_grid(
    bounds: tuple[float, float, float, float],
    resolution: float,
    origin: tuple[float, ...] | None,
    background: int,
    name: str,
) -> OccupancyGrid:
    """A background-filled grid whose cells cover ``bounds``."""
    xmin, ymin, xmax, ymax = bounds
    if origin is None:
        pose = (xmin, ymin, 0.0)
    else:
        pose = tuple(float(v) for v in origin)
        if len(pose) == 2:
            pose = (*pose, 0.0)
        if len(pose) != 3 or not all(map(math.isfinite, pose)):
            raise InvalidArgument(f"origin must be (x, y) or (x, y, yaw), got {origin!r}")
    probe = OccupancyGrid(np.zeros((1, 1), np.int8), resolution, pose)  # type: ignore[arg-type]
    corners = probe.world_to_grid([[xmin, ymin], [xmax, ymin], [xmin, ymax], [xmax, ymax]])
    # Whole cells of the origin's lattice that cover the bounds; the slack keeps
    # 40 m / 0.05 m at 800 cells although the quotient is 800.0000000000001.
    lo = np.floor(corners.min(axis=0) + _SIZE_SLACK_CELLS).astype(np.int64)
    hi = np.ceil(corners.max(axis=0) - _SIZE_SLACK_CELLS).astype(np.int64)
    width, height = (int(n) for n in np.maximum(hi - lo, 1))
    if np.any(lo != 0):
        x, y = probe.grid_to_world(lo.astype(float))[0]
        pose = (float(x), float(y), pose[2])
    data = np.full((height, width), background, dtype=np.int8)
    return OccupancyGrid(data, resolution, pose, name=name)  # type: ignore[arg-type]


# -------------------------------------------------------------------- rules
def _part_cells(grid: OccupancyGrid, part: BaseGeometry, rule: RasterRule) -> NDArray[np.int64]:
    """Cells ``(ix, iy)`` that ``part`` marks under ``rule``."""
    outline = part.boundary if part.geom_type == "Polygon" else part
    segs = _segments(grid, outline)
    band = _unique_cells(_segment_candidates(grid, _split_long(segs)), grid.width)
    shapely.prepare(part)
    if rule == "centre":
        xy = grid.cell_to_world(band)
        hit = shapely.intersects_xy(part, xy[:, 0], xy[:, 1])
    else:
        hit = shapely.intersects(_cell_squares(grid, band), part)
    cells = band[hit]
    if part.geom_type == "Polygon":
        cells = np.concatenate([cells, _interior_cells(grid, segs, band)])
    return cells


def _segments(grid: OccupancyGrid, outline: BaseGeometry) -> NDArray[np.float64]:
    """Segments (N, 4) ``u0 v0 u1 v1`` in grid units; a point is a zero-length segment."""
    if outline.is_empty:
        return np.empty((0, 4))
    coords, index = shapely.get_coordinates(shapely.get_parts(outline), return_index=True)
    uv = grid.world_to_grid(coords)
    if outline.geom_type in ("Point", "MultiPoint"):
        return np.hstack([uv, uv])
    same_line = index[1:] == index[:-1]
    return np.hstack([uv[:-1], uv[1:]])[same_line]


def _split_long(segs: NDArray[np.float64]) -> NDArray[np.float64]:
    """Cut segments into pieces at most ``_MAX_PIECE_CELLS`` long (same union).

    A long diagonal wall then tests ~17 window cells per piece instead of its
    whole bounding box, which grows with the square of its length.
    """
    length = np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1])
    pieces = np.maximum(1, np.ceil(length / _MAX_PIECE_CELLS)).astype(np.int64)
    seg_of = np.repeat(np.arange(len(segs)), pieces)
    k = np.arange(len(seg_of)) - np.repeat(np.cumsum(pieces) - pieces, pieces)
    t0 = (k / pieces[seg_of])[:, None]
    t1 = ((k + 1) / pieces[seg_of])[:, None]
    a, b = segs[seg_of, :2], segs[seg_of, 2:]
    return np.hstack([a + (b - a) * t0, a + (b - a) * t1])


def _segment_candidates(grid: OccupancyGrid, segs: NDArray[np.float64]) -> NDArray[np.int64]:
    """Cells whose square, grown by a tiny margin, meets a segment (a superset of the band)."""
    m = _PREFILTER_MARGIN_CELLS
    lo, hi = np.minimum(segs[:, :2], segs[:, 2:]), np.maximum(segs[:, :2], segs[:, 2:])
    # The closed square of cell i spans [i, i + 1]; floor(x - m) .. floor(x + m)
    # also catches the neighbour that a point on a grid line touches.
    first = np.maximum(np.floor(lo - m), 0).astype(np.int64)
    last = np.minimum(np.floor(hi + m), [grid.width - 1, grid.height - 1]).astype(np.int64)
    n = np.clip(last - first + 1, 0, None)
    # A piece spans at most (_MAX_PIECE_CELLS + 2)^2 window cells.
    step = max(1, _MAX_PAIRS_PER_BATCH // int((_MAX_PIECE_CELLS + 2) ** 2))
    found = [
        _sat_filter(segs[i : i + step], first[i : i + step], n[i : i + step], m)
        for i in range(0, len(segs), step)
    ]
    return np.concatenate(found) if found else np.empty((0, 2), np.int64)


def _sat_filter(
    segs: NDArray[np.float64], first: NDArray[np.int64], n: NDArray[np.int64], m: float
) -> NDArray[np.int64]:
    """Window cells of each segment that the segment's normal axis does not separate from it.

    The square's own axes are already satisfied by the bounding-box window.
    """
    count = n[:, 0] * n[:, 1]
    seg_of = np.repeat(np.arange(len(segs)), count)
    k = np.arange(len(seg_of)) - np.repeat(np.cumsum(count) - count, count)
    cells = first[seg_of] + np.stack([k % n[seg_of, 0], k // n[seg_of, 0]], axis=1)
    a, d = segs[seg_of, :2], segs[seg_of, 2:] - segs[seg_of, :2]
    length = np.hypot(d[:, 0], d[:, 1])
    rel = cells - a  # lower-left corner relative to the segment start
    # Cross products of the direction with the four corners: signed distance x length.
    cross0 = d[:, 0] * rel[:, 1] - d[:, 1] * rel[:, 0]
    corners = cross0[:, None] + np.stack(
        [np.zeros_like(cross0), -d[:, 1], d[:, 0], d[:, 0] - d[:, 1]], axis=1
    )
    tol = (m * length)[:, None]
    separated = np.all(corners > tol, axis=1) | np.all(corners < -tol, axis=1)
    return cells[~separated | (length == 0)]


def _interior_cells(
    grid: OccupancyGrid, segs: NDArray[np.float64], band: NDArray[np.int64]
) -> NDArray[np.int64]:
    """Cells outside the band whose centre is inside the polygon with boundary ``segs``.

    Even-odd rule on each row of cell centres ``v = iy + 0.5``: an edge crosses
    the row when ``min(v0, v1) <= v < max(v0, v1)`` (half-open, so a vertex on
    the row counts once), at ``u``; cells with centre right of ``u`` flip parity.
    """
    v_lo, v_hi = np.minimum(segs[:, 1], segs[:, 3]), np.maximum(segs[:, 1], segs[:, 3])
    row0 = max(0, math.ceil(v_lo.min() - 0.5))
    row1 = min(grid.height, math.ceil(v_hi.max() - 0.5))  # exclusive
    if row1 <= row0:
        return np.empty((0, 2), np.int64)
    first = np.clip(np.ceil(v_lo - 0.5), row0, row1).astype(np.int64)
    last = np.clip(np.ceil(v_hi - 0.5), row0, row1).astype(np.int64)  # exclusive
    count = last - first
    seg_of = np.repeat(np.arange(len(segs)), count)
    rows = first[seg_of] + np.arange(len(seg_of)) - np.repeat(np.cumsum(count) - count, count)
    s = segs[seg_of]
    u = s[:, 0] + (rows + 0.5 - s[:, 1]) * (s[:, 2] - s[:, 0]) / (s[:, 3] - s[:, 1])
    # Cell ix has its centre right of u when ix >= ceil(u - 0.5); cells where
    # that is ambiguous lie on the boundary, hence in the band.
    u_lo, u_hi = min(segs[:, 0].min(), segs[:, 2].min()), max(segs[:, 0].max(), segs[:, 2].max())
    col0 = max(0, math.ceil(u_lo - 0.5))
    col1 = min(grid.width, math.floor(u_hi - 0.5) + 1)  # exclusive
    if col1 <= col0:
        return np.empty((0, 2), np.int64)
    ncols = col1 - col0
    col = np.clip(np.ceil(u - 0.5) - col0, 0, ncols).astype(np.int64)
    flat = (rows - row0) * (ncols + 1) + col
    flips = np.bincount(flat, minlength=(row1 - row0) * (ncols + 1)).astype(np.uint8)
    flips = flips.reshape(row1 - row0, ncols + 1)[:, :-1]
    inside = (np.cumsum(flips, axis=1, dtype=np.uint8) & 1).astype(bool)
    keep = (band[:, 1] >= row0) & (band[:, 1] < row1) & (band[:, 0] >= col0) & (band[:, 0] < col1)
    inside[band[keep, 1] - row0, band[keep, 0] - col0] = False
    iy, ix = np.nonzero(inside)
    return np.stack([ix + col0, iy + row0], axis=1).astype(np.int64)


def _unique_cells(cells: NDArray[np.int64], width: int) -> NDArray[np.int64]:
    flat = np.unique(cells[:, 1] * width + cells[:, 0])
    return np.stack([flat % width, flat // width], axis=1)


def _cell_squares(grid: OccupancyGrid, cells: NDArray[np.int64]) -> NDArray[np.object_]:
    """The closed squares of ``cells`` as world-frame polygons (the documented definition)."""
    offsets = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0, 0]], float)
    uv = (cells[:, None, :] + offsets[None]).reshape(-1, 2)
    return shapely.polygons(grid.grid_to_world(uv).reshape(-1, 5, 2))
