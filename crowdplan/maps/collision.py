"""Collision checking of the robot against an occupancy grid.

Two robot models:

* :class:`DiscChecker` — the robot as a disc of radius ``r``, through the
  grid's clearance field (a pose is free when its cell is not inflated, i.e.
  the nearest obstacle cell centre is farther than ``r``). Segments are free
  when every cell they touch (closed squares, see ``maps.traversal``) is free,
  which is exact for the cell model and never misses a thin wall.
* :class:`FootprintChecker` — the robot as a polygon footprint posed at
  ``(x, y, yaw)``, against the obstacle cells as squares. Backed by
  python-fcl (convex pieces against a tree of boxes) or by shapely (an
  STRtree of boxes); both give the same answer and each checks the other in
  the tests. Touching an obstacle's boundary counts as collision. A straight
  motion is checked at poses no farther apart than half a cell, for any point
  of the footprint.

Cells outside the map are obstacles for both models.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crowdplan.core import InvalidArgument
from crowdplan.core.fields import one_of, validate
from crowdplan.maps.grid import OccupancyGrid, UnknownPolicy
from crowdplan.maps.traversal import segments_touch_mask

if TYPE_CHECKING:  # fcl and shapely load with the first footprint checker, not with A*
    import fcl

__all__ = ["DiscChecker", "FootprintChecker", "obstacle_boxes"]


def _points(xy: ArrayLike, what: str, columns: int = 2) -> NDArray[np.float64]:
    pts = np.asarray(xy, dtype=np.float64)
    if pts.ndim == 1:
        pts = pts[None, :]
    if pts.ndim != 2 or pts.shape[1] < columns:
        raise InvalidArgument(f"{what} must have shape (N, {columns}), got {pts.shape}")
    return pts


@dataclass(frozen=True, eq=False)
class DiscChecker:
    """Collision checks for a disc robot of ``radius`` metres.

    Examples
    --------
    >>> import numpy as np
    >>> data = np.zeros((10, 10), np.int8); data[:, 5] = 100  # a wall at x in [0.5, 0.6)
    >>> checker = DiscChecker(OccupancyGrid(data, resolution=0.1), radius=0.15)
    >>> checker.poses_free([[0.2, 0.5], [0.4, 0.5]]).tolist()
    [True, False]
    >>> checker.segments_free([[0.2, 0.5]], [[0.9, 0.5]]).tolist()
    [False]
    """

    grid: OccupancyGrid
    radius: float = 0.0
    unknown: UnknownPolicy = "occupied"
    blocked: NDArray[np.bool_] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "blocked", self.grid.inflated_mask(self.radius, self.unknown))

    def poses_free(self, xy: ArrayLike) -> NDArray[np.bool_]:
        """Whether the disc centred at each point (N, 2) (extra columns ignored) is free."""
        return self.grid.is_free(_points(xy, "positions")[:, :2], self.radius, self.unknown)

    def segments_free(self, p0: ArrayLike, p1: ArrayLike) -> NDArray[np.bool_]:
        """Whether the disc can slide along each straight segment ``p0[i] -> p1[i]``."""
        a = self.grid.world_to_grid(_points(p0, "segment starts")[:, :2])
        b = self.grid.world_to_grid(_points(p1, "segment ends")[:, :2])
        return ~segments_touch_mask(self.blocked, a, b)

    def path_free(self, positions: ArrayLike) -> bool:
        """Whether a whole polyline (N, 2) is collision-free."""
        pts = _points(positions, "path")[:, :2]
        if len(pts) == 1:
            return bool(self.poses_free(pts)[0])
        return bool(self.segments_free(pts[:-1], pts[1:]).all())


def obstacle_boxes(mask: NDArray[np.bool_]) -> NDArray[np.int64]:
    """Cover the set cells of ``mask`` (H, W) with row runs ``(ix0, iy, ix1)``, ix1 exclusive.

    Examples
    --------
    >>> import numpy as np
    >>> obstacle_boxes(np.array([[1, 1, 0, 1]], bool)).tolist()
    [[0, 0, 2], [3, 0, 4]]
    """
    m = np.asarray(mask, dtype=bool)
    padded = np.zeros((m.shape[0], m.shape[1] + 2), dtype=np.int8)
    padded[:, 1:-1] = m
    edges = np.diff(padded, axis=1)
    rows_s, starts = np.nonzero(edges == 1)
    _, ends = np.nonzero(edges == -1)  # same row order: nonzero scans row-major
    return np.column_stack([starts, rows_s, ends]).astype(np.int64)


def _convex_pieces(footprint: NDArray[np.float64]) -> list[NDArray[np.float64]]:
    import shapely

    poly = shapely.Polygon(footprint)
    if not poly.is_valid or poly.area <= 0:
        raise InvalidArgument("footprint must be a simple polygon with positive area")
    if poly.equals(poly.convex_hull):
        return [np.asarray(poly.exterior.coords)[:-1]]
    tris = shapely.constrained_delaunay_triangles(poly)
    return [np.asarray(t.exterior.coords)[:-1] for t in shapely.get_parts(tris)]


def _prism(vertices: NDArray[np.float64], half_height: float) -> fcl.Convex:
    import fcl

    n = len(vertices)
    verts = np.vstack(
        [
            np.column_stack([vertices, np.full(n, -half_height)]),
            np.column_stack([vertices, np.full(n, half_height)]),
        ]
    )
    faces = [n, *range(n - 1, -1, -1), n, *range(n, 2 * n)]  # bottom (reversed), top
    for i in range(n):
        j = (i + 1) % n
        faces += [4, i, j, n + j, n + i]
    return fcl.Convex(verts, 2 + n, np.array(faces, dtype=np.int64))


@dataclass(frozen=True, eq=False)
class FootprintChecker:
    """Collision checks for a polygon footprint at poses ``(x, y, yaw)``.

    Parameters
    ----------
    grid : OccupancyGrid
        The map; obstacle cells (under ``unknown``) are squares.
    footprint : array_like, shape (M, 2)
        Polygon vertices in the robot frame (x forward, y left), metres.
    unknown : {"occupied", "free"}
        Policy for unknown cells.
    backend : {"fcl", "shapely"}
        Geometry engine.

    Examples
    --------
    >>> import numpy as np
    >>> data = np.zeros((20, 20), np.int8); data[10, 10] = 100  # cell [1.0, 1.1)^2
    >>> box = [[-0.3, -0.2], [0.3, -0.2], [0.3, 0.2], [-0.3, 0.2]]
    >>> checker = FootprintChecker(OccupancyGrid(data, 0.1), box)
    >>> checker.poses_free([[1.05, 0.75, 0.0], [1.05, 0.75, np.pi / 2]]).tolist()
    [True, False]
    """

    grid: OccupancyGrid
    footprint: NDArray[np.float64]
    unknown: UnknownPolicy = "occupied"
    backend: Literal["fcl", "shapely"] = one_of("fcl", "shapely", default="fcl")
    _state: dict = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        fp = np.array(self.footprint, dtype=np.float64)
        if fp.ndim != 2 or fp.shape[1] != 2 or len(fp) < 3:
            raise InvalidArgument(f"footprint must be (M >= 3, 2) vertices, got {fp.shape}")
        object.__setattr__(self, "footprint", fp)
        validate(self)
        boxes = self._boxes_local()
        if self.backend == "fcl":
            import fcl

            self._state["manager"] = self._fcl_manager(boxes)
            self._state["pieces"] = [
                fcl.CollisionObject(_prism(p, 0.25)) for p in _convex_pieces(fp)
            ]
        else:
            import shapely

            geoms = shapely.box(boxes[:, 0], boxes[:, 1], boxes[:, 2], boxes[:, 3])
            self._state["tree"] = shapely.STRtree(geoms)
            self._state["polygon"] = shapely.Polygon(fp)

    @property
    def radius(self) -> float:
        """Radius of the smallest origin-centred disc containing the footprint."""
        return float(np.linalg.norm(self.footprint, axis=1).max())

    def _boxes_local(self) -> NDArray[np.float64]:
        """Obstacle squares and four border slabs as (xmin, ymin, xmax, ymax) in the map frame."""
        res = self.grid.resolution
        runs = obstacle_boxes(self.grid.obstacle_mask(self.unknown)).astype(np.float64)
        boxes = np.column_stack([runs[:, 0], runs[:, 1], runs[:, 2], runs[:, 1] + 1]) * res
        w, h = self.grid.size_m
        pad = max(w, h) + self.radius + 1.0
        border = np.array(
            [
                [-pad, -pad, 0, h + pad],
                [w, -pad, w + pad, h + pad],
                [-pad, -pad, w + pad, 0],
                [-pad, h, w + pad, h + pad],
            ]
        )
        return np.vstack([boxes, border])

    @staticmethod
    def _fcl_manager(boxes: NDArray[np.float64]) -> fcl.DynamicAABBTreeCollisionManager:
        import fcl

        objects = []
        for xmin, ymin, xmax, ymax in boxes:
            shape = fcl.Box(xmax - xmin, ymax - ymin, 1.0)
            centre = np.array([(xmin + xmax) / 2, (ymin + ymax) / 2, 0.0])
            objects.append(fcl.CollisionObject(shape, fcl.Transform(centre)))
        manager = fcl.DynamicAABBTreeCollisionManager()
        manager.registerObjects(objects)
        manager.setup()
        return manager

    def _to_local(self, poses: NDArray[np.float64]) -> NDArray[np.float64]:
        local_xy = self.grid.world_to_grid(poses[:, :2]) * self.grid.resolution
        return np.column_stack([local_xy, poses[:, 2] - self.grid.origin[2]])

    def poses_free(self, poses: ArrayLike) -> NDArray[np.bool_]:
        """Whether the footprint at each pose (N, 3) is collision-free."""
        local = self._to_local(_points(poses, "poses", columns=3))
        if self.backend == "fcl":
            return np.array([not self._fcl_hit(p) for p in local], dtype=bool)
        return np.array([not self._shapely_hit(p) for p in local], dtype=bool)

    def _fcl_hit(self, pose: NDArray[np.float64]) -> bool:
        import fcl

        c, s = np.cos(pose[2]), np.sin(pose[2])
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        tf = fcl.Transform(rot, np.array([pose[0], pose[1], 0.0]))
        for piece in self._state["pieces"]:
            piece.setTransform(tf)
            data = fcl.CollisionData()
            self._state["manager"].collide(piece, data, fcl.defaultCollisionCallback)
            if data.result.is_collision:
                return True
        return False

    def _shapely_hit(self, pose: NDArray[np.float64]) -> bool:
        import shapely

        c, s = np.cos(pose[2]), np.sin(pose[2])
        moved = shapely.transform(
            self._state["polygon"], lambda p: p @ np.array([[c, s], [-s, c]]) + pose[:2]
        )
        return len(self._state["tree"].query(moved, predicate="intersects")) > 0

    def motion_poses(self, pose0: ArrayLike, pose1: ArrayLike) -> NDArray[np.float64]:
        """Poses along a straight motion, no point of the footprint moving over half a cell.

        Yaw is interpolated along the shorter arc.
        """
        a = _points(pose0, "pose", 3)[0, :3]
        b = _points(pose1, "pose", 3)[0, :3]
        dyaw = (b[2] - a[2] + np.pi) % (2 * np.pi) - np.pi
        sweep = np.hypot(*(b[:2] - a[:2])) + abs(dyaw) * self.radius
        n = max(1, int(np.ceil(sweep / (0.5 * self.grid.resolution))))
        t = np.linspace(0.0, 1.0, n + 1)[:, None]
        return np.column_stack([a[:2] + t * (b[:2] - a[:2]), a[2] + t[:, 0] * dyaw])

    def segments_free(self, p0: ArrayLike, p1: ArrayLike) -> NDArray[np.bool_]:
        """Whether each straight motion ``p0[i] -> p1[i]`` between poses (N, 3) is free."""
        a = _points(p0, "motion starts", 3)
        b = _points(p1, "motion ends", 3)
        if a.shape != b.shape:
            raise InvalidArgument(f"motion starts {a.shape} and ends {b.shape} differ")
        return np.array(
            [bool(self.poses_free(self.motion_poses(x, y)).all()) for x, y in zip(a, b)],
            dtype=bool,
        )
