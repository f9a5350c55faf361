"""Obstacles from laser scans, as convex polygons and as half-planes for the MPC.

The pipeline of the wheelchair case study (*Control of Mobile Robots: case
studies*, "Autonomous navigation of a personal mobility device", "Obstacle
avoidance"):

1. :func:`scan_to_points` -- ranges to world-frame points (the roto-translation
   of the point cloud), dropping invalid returns;
2. :func:`extract_obstacles` -- clusters by relative position, outliers and
   redundant points removed, each cluster convexified (by default into its
   Douglas-Peucker line segments, each one convex: the hull of a concave
   cluster such as a room corner would cover free space);
3. :func:`half_planes` -- one linear constraint per object, between it and
   point P; together they bound a convex admissible region containing P.

Obstacles become *constraints* of the MPC, not penalties in its cost: the
robotic-arm MPC report ("MPC for Robotic Arm Path Planning and Control") found a
penalty formulation "could be presented with situations where the penalty
incurred is insufficient to prevent collision".
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from crowdplan.core import InvalidArgument
from crowdplan.tracking.base import as_obstacles

__all__ = [
    "convex_hull",
    "douglas_peucker",
    "extract_obstacles",
    "half_planes",
    "polyline_segments",
    "scan_to_points",
]


def scan_to_points(
    ranges: ArrayLike,
    angles: ArrayLike,
    sensor_pose: ArrayLike,
    *,
    range_min: float = 0.05,
    range_max: float = 8.0,
) -> NDArray[np.float64]:
    """Laser ranges to world-frame points, in scan order.

    Parameters
    ----------
    ranges : array_like (M,)
        Measured ranges, m.  Returns that are NaN, ``+-inf``, below
        ``range_min`` or above ``range_max`` are dropped (the ROS
        ``sensor_msgs/LaserScan`` rule: such values mean "no echo" or "too close
        to trust").
    angles : array_like (M,)
        Beam angles in the sensor frame, rad (counter-clockwise from its x axis).
    sensor_pose : array_like (3,)
        ``(x, y, theta)`` of the sensor in the world frame.  For the
        wheelchair's two scanners call once per scanner and concatenate.
    range_min, range_max : float
        Valid range interval (the Sick TiM 561 reaches 8 m).

    Returns
    -------
    ndarray (K, 2)
        World points of the valid returns, ``K <= M``, in scan order.

    Raises
    ------
    InvalidArgument
        Shapes differ, or an angle or the pose is not finite.

    Examples
    --------
    >>> scan_to_points([1.0, np.inf, np.nan, 2.0], [0.0, 0.1, 0.2, np.pi / 2],
    ...                (1.0, 0.0, 0.0)).round(6).tolist()
    [[2.0, 0.0], [1.0, 2.0]]
    """
    r = np.asarray(ranges, dtype=float).reshape(-1)
    a = np.asarray(angles, dtype=float).reshape(-1)
    pose = np.asarray(sensor_pose, dtype=float).reshape(-1)
    if r.shape != a.shape:
        raise InvalidArgument(f"ranges {r.shape} and angles {a.shape} must have the same shape")
    if pose.shape != (3,) or not np.all(np.isfinite(pose)):
        raise InvalidArgument(f"sensor_pose must be a finite (x, y, theta), got {pose.tolist()}")
    if not np.all(np.isfinite(a)):
        raise InvalidArgument("scan angles must be finite")
    if not (0 <= range_min < range_max):
        raise InvalidArgument(f"need 0 <= range_min < range_max, got {range_min}, {range_max}")
    with np.errstate(invalid="ignore"):
        keep = np.isfinite(r) & (r >= range_min) & (r <= range_max)
    r, a = r[keep], a[keep] + pose[2]
    return np.column_stack((pose[0] + r * np.cos(a), pose[1] + r * np.sin(a)))


def _segment_distances(pts: NDArray, a: NDArray, b: NDArray) -> NDArray:
    """Distance of every point to the segment ``a b``."""
    ab = b - a
    den = float(ab @ ab)
    if den == 0.0:
        return np.hypot(*(pts - a).T)
    lam = np.clip((pts - a) @ ab / den, 0.0, 1.0)
    return np.hypot(*(pts - a - lam[:, None] * ab).T)


def douglas_peucker(polyline: ArrayLike, tolerance: float) -> NDArray[np.float64]:
    """Ramer-Douglas-Peucker simplification of an open polyline.

    Keeps the end points and every point needed so that each dropped point is
    within ``tolerance`` of the simplified polyline.  Distances are to the
    *segments* (not to their infinite lines), which makes that guarantee hold
    even for zigzags.

    Examples
    --------
    >>> douglas_peucker([[0, 0], [1, 0.01], [2, 0], [2, 1]], 0.05).tolist()
    [[0.0, 0.0], [2.0, 0.0], [2.0, 1.0]]
    """
    pts = np.asarray(polyline, dtype=float)
    if not tolerance >= 0:
        raise InvalidArgument(f"tolerance must be >= 0, got {tolerance}")
    n = len(pts)
    if n <= 2:
        return pts.copy()
    keep = np.zeros(n, dtype=bool)
    keep[[0, -1]] = True
    stack = [(0, n - 1)]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        d = _segment_distances(pts[i + 1 : j], pts[i], pts[j])
        k = int(np.argmax(d))
        if d[k] > tolerance:
            m = i + 1 + k
            keep[m] = True
            stack.extend(((i, m), (m, j)))
    return pts[keep]


def convex_hull(points: ArrayLike) -> NDArray[np.float64]:
    """Convex hull, counter-clockwise, without collinear vertices.

    Andrew's monotone chain; degenerate input gives one vertex (all points
    equal) or two (all points collinear) instead of an error.

    Examples
    --------
    >>> convex_hull([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5], [0.5, 0]]).tolist()
    [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
    >>> convex_hull([[0, 0], [1, 1], [2, 2]]).tolist()
    [[0.0, 0.0], [2.0, 2.0]]
    """
    pts = np.unique(np.asarray(points, dtype=float).reshape(-1, 2), axis=0)  # sorted by x, y
    if len(pts) <= 2:
        return pts

    def chain(seq: NDArray) -> list[NDArray]:
        out: list[NDArray] = []
        for q in seq:
            while len(out) >= 2 and _cross(out[-2], out[-1], q) <= 0:
                out.pop()
            out.append(q)
        return out

    lower, upper = chain(pts), chain(pts[::-1])
    hull = np.array(lower[:-1] + upper[:-1])
    return hull if len(hull) >= 2 else pts[[0, -1]]


def _cross(o: NDArray, a: NDArray, b: NDArray) -> float:
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


def extract_obstacles(
    points: ArrayLike,
    cluster_distance: float = 0.3,
    min_points: int = 2,
    dp_tolerance: float = 0.05,
    shape: Literal["segments", "hull"] = "segments",
) -> list[NDArray[np.float64]]:
    """Cluster world points into convex obstacles.

    Steps, as in the case study:

    1. **Clusters by relative position**: single linkage -- two points are in
       the same cluster when a chain of points less than ``cluster_distance``
       apart joins them, so a gap wider than that (a door, a passage between
       people) separates two objects.
    2. **Outliers**: clusters of fewer than ``min_points`` points are dropped
       (isolated returns: dust, a beam grazing an edge).
    3. **Redundant points**: :func:`douglas_peucker` on the cluster's outline,
       taken in input order (scan order, as :func:`scan_to_points` returns it).
    4. **Convexified**.  ``shape="segments"`` (the default): the outline is cut
       where two points consecutive in input order are more than
       ``cluster_distance`` apart, each piece is simplified, and *every
       segment* of each simplified piece is one convex obstacle ``(2, 2)`` (a
       piece that simplifies to one point gives ``(1, 2)``).  ``shape="hull"``:
       the :func:`convex_hull` of the whole simplified cluster (the literal
       reading of the source).

    Why segments are the default (a documented deviation): a cluster is
    convex only for a post, a leg or a straight wall.  The two walls of a
    room corner, or an L-shaped counter, form one cluster whose hull spans
    the free space between them -- the chair's half-plane then cuts away the
    room it is in.  A line segment is convex, so "each cluster convexified"
    holds per segment, and a segment never covers more than ``dp_tolerance``
    of free space beyond the measured outline.

    Guarantee (both shapes): every point of a kept cluster is within
    ``dp_tolerance`` of one of its obstacles (the dropped points are within
    it of the simplified outline).  So :func:`half_planes` with ``margin >=
    dp_tolerance`` keeps every measured point out of the admissible region.

    Parameters
    ----------
    points : array_like (M, 2)
        Finite world points (``M`` may be 0), in scan order.
    cluster_distance : float
        Largest gap inside one object, m.
    min_points : int
        Smallest cluster kept.
    dp_tolerance : float
        Douglas-Peucker tolerance, m.
    shape : {"segments", "hull"}
        One obstacle per simplified segment, or one hull per cluster.

    Returns
    -------
    list of ndarray (K, 2)
        Convex polygons, ``K >= 1`` (``K = 1`` a point, ``K = 2`` a segment;
        hulls counter-clockwise), in order of their cluster's first point.

    Examples
    --------
    >>> wall = np.column_stack((np.linspace(0, 1, 11), np.full(11, 2.0)))
    >>> post = np.array([[3.0, 0.0], [3.1, 0.05], [3.0, 0.1]])
    >>> [p.shape for p in extract_obstacles(np.vstack((wall, post, [[9.0, 9.0]])), shape="hull")]
    [(2, 2), (3, 2)]

    A room corner: two segments, where the hull would be the triangle
    spanning the room.

    >>> corner = np.vstack((np.column_stack((np.linspace(0, 2, 21), np.zeros(21))),
    ...                     np.column_stack((np.full(20, 2.0), np.linspace(0.1, 2, 20)))))
    >>> [s.tolist() for s in extract_obstacles(corner)]
    [[[0.0, 0.0], [2.0, 0.0]], [[2.0, 0.0], [2.0, 2.0]]]
    >>> extract_obstacles(corner, shape="hull")[0].shape
    (3, 2)
    """
    pts = np.asarray(points, dtype=float)
    if pts.size == 0:
        return []
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise InvalidArgument(f"points must have shape (M, 2), got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise InvalidArgument("points must be finite (scan_to_points drops invalid returns)")
    if not (cluster_distance > 0 and dp_tolerance >= 0 and min_points >= 1):
        raise InvalidArgument("need cluster_distance > 0, dp_tolerance >= 0, min_points >= 1")
    if shape not in ("segments", "hull"):
        raise InvalidArgument(f"shape must be 'segments' or 'hull', got {shape!r}")
    labels = _clusters(pts, cluster_distance)
    # Clusters in order of first appearance; points keep their input (scan) order.
    _, first = np.unique(labels, return_index=True)
    polygons: list[NDArray[np.float64]] = []
    for lab in labels[np.sort(first)]:
        members = pts[labels == lab]
        if len(members) < min_points:
            continue
        if shape == "hull":
            polygons.append(convex_hull(douglas_peucker(members, dp_tolerance)))
        else:
            polygons.extend(polyline_segments(members, cluster_distance, dp_tolerance))
    return polygons


def polyline_segments(points: ArrayLike, gap: float, tolerance: float) -> list[NDArray[np.float64]]:
    """Ordered points cut at gaps, simplified, and split into their segments.

    The points are cut wherever two consecutive ones are more than ``gap``
    apart; each piece is simplified by :func:`douglas_peucker` to ``tolerance``
    and every segment of it is returned as a ``(2, 2)`` array (a piece that
    simplifies to one point as ``(1, 2)``).  Every input point lies within
    ``tolerance`` of a returned segment.

    Examples
    --------
    >>> [s.tolist() for s in polyline_segments([[0, 0], [1, 0], [2, 0.01], [5, 0]], 1.5, 0.05)]
    [[[0.0, 0.0], [2.0, 0.01]], [[5.0, 0.0]]]
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts) == 0:
        return []
    cuts = np.flatnonzero(np.hypot(*np.diff(pts, axis=0).T) > gap) + 1
    out: list[NDArray[np.float64]] = []
    for piece in np.split(pts, cuts):
        line = douglas_peucker(piece, tolerance)
        if len(line) == 1:
            out.append(line.copy())
        out.extend(line[i : i + 2].copy() for i in range(len(line) - 1))
    return out


def _clusters(pts: NDArray[np.float64], radius: float) -> NDArray[np.int64]:
    pairs = cKDTree(pts).query_pairs(radius, output_type="ndarray")
    n = len(pts)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    return connected_components(graph, directed=False)[1]


def half_planes(
    polygons: Sequence[ArrayLike], p: ArrayLike, margin: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """One half-plane per convex polygon, between it and the point ``p``.

    For polygon ``j`` let ``c`` be its point closest to ``p`` and ``d = |c - p|``.

    * **P outside the polygon** (``d > 0``): the normal is ``n = (c - p) / d``
      and the offset ``n . c - min(margin, d)``.  When ``d > margin`` this is
      the separating line through ``c`` shifted towards ``p`` by ``margin``:
      the polygon grown by ``margin`` lies entirely in ``n . x >= offset``
      (it may touch the boundary), and ``p`` is strictly inside.  When ``p``
      is already within the margin the line passes through ``p``: ``p`` stays
      admissible, but it may not move any closer to the polygon.
    * **P inside the polygon** (or on its boundary): the edge of least
      penetration is chosen, and the line through ``p`` parallel to it, with
      ``n`` pointing into the polygon: ``p`` may only move out across that edge.
    * **P exactly on a point or segment obstacle**: the line through ``p``
      with ``n`` the left normal of the segment (``(1, 0)`` for a point).

    Hence ``normals @ p <= offsets`` always: the intersection of the
    half-planes is a convex region that contains ``p``.

    Parameters
    ----------
    polygons : sequence of array_like (K, 2)
        Convex polygons, either orientation, ``K >= 1``.
    p : array_like (2,)
        The controlled point (point P of the wheelchair).
    margin : float
        Clearance, m (the robot's radius around P).

    Returns
    -------
    normals : ndarray (M, 2)
        Unit normals; ``M = len(polygons)``.
    offsets : ndarray (M,)
        The admissible region is ``normals @ x <= offsets``.

    Examples
    --------
    >>> n, l = half_planes([[[2, -1], [3, -1], [3, 1], [2, 1]]], (0, 0), 0.5)
    >>> n.tolist(), l.tolist()
    ([[1.0, 0.0]], [1.5])
    """
    polys = as_obstacles(polygons)
    pa = np.asarray(p, dtype=float).reshape(-1)
    if pa.shape != (2,) or not np.all(np.isfinite(pa)):
        raise InvalidArgument(f"p must be a finite (x, y), got {np.asarray(p).tolist()}")
    if not (math.isfinite(margin) and margin >= 0):
        raise InvalidArgument(f"margin must be finite and >= 0, got {margin}")
    return planes_unchecked(polys, pa, margin)


@dataclass(frozen=True, eq=False)
class PackedPolygons:
    """Validated polygons in one array: polygon ``j`` is ``verts[starts[j]:starts[j + 1]]``.

    What the compiled half-plane rule reads; a tracker packs a step's
    obstacles once for its several calls.  ``len()`` is the polygon count.
    """

    verts: NDArray[np.float64]
    starts: NDArray[np.int64]

    def __len__(self) -> int:
        return len(self.starts) - 1


def pack_polygons(polys: list[NDArray[np.float64]]) -> PackedPolygons:
    """Pack polygons already validated (:func:`crowdplan.tracking.base.as_obstacles`)."""
    starts = np.zeros(len(polys) + 1, dtype=np.int64)
    if not polys:
        return PackedPolygons(np.zeros((0, 2)), starts)
    np.cumsum([len(q) for q in polys], out=starts[1:])
    return PackedPolygons(np.concatenate(polys), starts)


def planes_unchecked(
    polys: list[NDArray[np.float64]] | PackedPolygons, pa: NDArray[np.float64], margin: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """:func:`half_planes` for input already validated (the trackers' hot path)."""
    packed = polys if isinstance(polys, PackedPolygons) else pack_polygons(polys)
    if not len(packed):
        return np.zeros((0, 2)), np.zeros(0)
    return _planes_kernel(packed.verts, packed.starts, pa, float(margin))


def nearest_planes(
    normals: NDArray[np.float64], offsets: NDArray[np.float64], p: NDArray[np.float64], k: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The ``k`` half-planes ``normals x <= offsets`` nearest ``p`` (all if no more).

    Nearest by ``offsets - normals p``, the distance from ``p`` to each plane
    (the trackers' rule for more obstacles than QP slots).

    Examples
    --------
    >>> n = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]])
    >>> nearest_planes(n, np.array([3.0, 1.0, 2.0]), np.zeros(2), 2)[1].tolist()
    [1.0, 2.0]
    """
    if len(offsets) <= k:
        return normals, offsets
    keep = np.argsort(offsets - normals @ p)[:k]
    return normals[keep], offsets[keep]


@nb.njit(cache=True, nogil=True)
def _planes_kernel(verts, starts, p, margin):
    """The rule of :func:`half_planes` for polygons ``verts[starts[j]:starts[j + 1]]``.

    Compiled: the trackers call it two or three times per 0.2 s control step
    on 10-40 polygons, where numpy's per-call overhead was ~0.15 ms a call.
    """
    m = len(starts) - 1
    normals = np.zeros((m, 2))
    offsets = np.zeros(m)
    px, py = p[0], p[1]
    for j in range(m):
        s0, n = starts[j], starts[j + 1] - starts[j]
        # Orientation from the signed area (shoelace), so either winding works.
        area2, perimeter = 0.0, 0.0
        for i in range(n):
            ax, ay = verts[s0 + i, 0], verts[s0 + i, 1]
            bx, by = verts[s0 + (i + 1) % n, 0], verts[s0 + (i + 1) % n, 1]
            area2 += ax * by - ay * bx
            perimeter += math.hypot(bx - ax, by - ay)
        scale = max(perimeter, 1e-300) ** 2
        orient = math.copysign(1.0, area2) if abs(area2) > 1e-12 * scale else 0.0
        inside = orient != 0.0
        best_d, best_i, cx, cy = math.inf, 0, 0.0, 0.0
        least_depth, least_i = math.inf, 0
        for i in range(n):
            ax, ay = verts[s0 + i, 0], verts[s0 + i, 1]
            abx = verts[s0 + (i + 1) % n, 0] - ax
            aby = verts[s0 + (i + 1) % n, 1] - ay
            den = abx * abx + aby * aby
            length = math.hypot(abx, aby)
            lam = ((px - ax) * abx + (py - ay) * aby) / den if den > 0 else 0.0
            lam = min(max(lam, 0.0), 1.0)
            qx, qy = ax + lam * abx, ay + lam * aby
            d = math.hypot(qx - px, qy - py)
            if d < best_d:  # first minimum, as np.argmin
                best_d, best_i, cx, cy = d, i, qx, qy
            depth = (abx * (py - ay) - aby * (px - ax)) * orient / (length if length > 0 else 1.0)
            inside = inside and depth >= 0.0  # >= 0 on the inner side of every edge
            if depth < least_depth:
                least_depth, least_i = depth, i
        if not inside and best_d > 0:
            nx, ny = (cx - px) / best_d, (cy - py) / best_d
            normals[j, 0], normals[j, 1] = nx, ny
            offsets[j] = nx * cx + ny * cy - min(margin, best_d)
            continue
        # P inside: the edge of least penetration's inward normal; P on the polygon:
        # the left normal of the closest edge ((1, 0) for a point).  Both through P.
        i = least_i if inside else best_i
        abx = verts[s0 + (i + 1) % n, 0] - verts[s0 + i, 0]
        aby = verts[s0 + (i + 1) % n, 1] - verts[s0 + i, 1]
        length = math.hypot(abx, aby)
        if length > 0:
            nx, ny = -aby / length, abx / length
        else:
            nx, ny = 1.0, 0.0
        if inside:  # minus the outward normal, -(-left * orient)
            nx, ny = nx * orient, ny * orient
        normals[j, 0], normals[j, 1] = nx, ny
        offsets[j] = nx * px + ny * py
    return normals, offsets
