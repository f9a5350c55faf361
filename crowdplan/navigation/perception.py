"""What the navigator makes of its laser scans.

Every control cycle the scans become world points and convex obstacles
(:func:`perceive`), which the tracker gets as half-plane constraints. The
planner loop also keeps an :class:`ObstacleMemory`: the scan points that the
static map does not explain and that are not tracked people, remembered for a
few seconds so that replanning can route around unmapped obstacles. Telling
obstacles from people matters: a person's returns remembered as an obstacle
would block the path the person has long left.

Examples
--------
>>> import numpy as np
>>> scan = (np.full(3, 2.0), np.radians([-5, 0, 5]), (0.0, 0.0, 0.0))  # a wall 2 m ahead
>>> points, obstacles = perceive([scan], "segments")
>>> points.shape, len(obstacles)
((3, 2), 1)
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crowdplan.core import InvalidArgument
from crowdplan.humans.state import Pedestrians
from crowdplan.maps.grid import OccupancyGrid, UnknownPolicy
from crowdplan.tracking.obstacles import extract_obstacles, polyline_segments, scan_to_points

__all__ = ["ObstacleMemory", "perceive", "scan_segments"]


def scan_segments(
    points: ArrayLike, gap: float = 0.3, min_points: int = 2, tolerance: float = 0.05
) -> list[NDArray[np.float64]]:
    """Convex obstacles of one scan as line segments, splitting concave walls.

    The points (M, 2) must be in scan order. They are cut wherever two
    consecutive points are more than ``gap`` apart (laser segmentation by
    relative position); pieces of fewer than ``min_points`` points are outliers;
    each piece is simplified by Douglas-Peucker to ``tolerance`` and every
    segment of the simplified polyline is one convex obstacle ``(2, 2)`` (a
    piece that simplifies to one point gives ``(1, 2)``). Every kept point lies
    within ``tolerance`` of a segment.

    Unlike the convex hull of a whole cluster, this never covers free space: the
    hull of the two walls of a room corner spans the room.

    Examples
    --------
    >>> corner = np.vstack([np.column_stack([np.linspace(0, 2, 21), np.zeros(21)]),
    ...                     np.column_stack([np.full(20, 2.0), np.linspace(0.1, 2, 20)])])
    >>> [s.round(3).tolist() for s in scan_segments(corner)]
    [[[0.0, 0.0], [2.0, 0.0]], [[2.0, 0.0], [2.0, 2.0]]]
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(pts) == 0:
        return []
    cuts = np.flatnonzero(np.linalg.norm(np.diff(pts, axis=0), axis=1) > gap) + 1
    out: list[NDArray[np.float64]] = []
    for piece in np.split(pts, cuts):
        if len(piece) >= min_points:
            out.extend(polyline_segments(piece, gap, tolerance))
    return out


def perceive(
    scans: Sequence[tuple[ArrayLike, ArrayLike, ArrayLike]], model: str
) -> tuple[NDArray[np.float64], list[NDArray[np.float64]]]:
    """World points of all scans and the convex obstacles extracted from them.

    ``model`` is :attr:`NavigatorConfig.obstacle_model
    <crowdplan.navigation.NavigatorConfig>`: ``"segments"`` (per scan, each
    cluster split into its Douglas-Peucker segments) or ``"clusters"`` (one
    convex hull per cluster of all scans).
    """
    parts = []
    for i, scan in enumerate(scans):
        try:
            ranges, angles, sensor_pose = scan
        except (TypeError, ValueError):
            raise InvalidArgument(
                f"scan {i} must be a (ranges, angles, sensor_pose) triple"
            ) from None
        parts.append(np.asarray(scan_to_points(ranges, angles, sensor_pose), dtype=np.float64))
    points = np.vstack(parts) if parts else np.zeros((0, 2))
    if model == "segments":
        # Per scan: scan order is what tells neighbouring points along a wall.
        obstacles = [seg for part in parts for seg in extract_obstacles(part)]
    else:
        obstacles = list(extract_obstacles(points, shape="hull")) if len(points) else []
    return points, obstacles


class ObstacleMemory:
    """Unmapped scan points and when they were last seen.

    A scan point is unmapped when it lies on the map farther than
    ``known_tolerance`` from every mapped obstacle cell (``unknown`` cells count
    as the policy says) and, when people are given, outside every person's
    radius plus ``people_margin``.

    Parameters
    ----------
    grid : OccupancyGrid
        The static map.
    unknown : {"occupied", "free"}
        Unknown-cell policy of the map's clearance.
    known_tolerance, people_margin : float
        See :class:`~crowdplan.navigation.NavigatorConfig`, m.

    Examples
    --------
    >>> from crowdplan.maps.grid import OCCUPIED
    >>> data = np.zeros((20, 20), np.int8)
    >>> data[:, 0] = OCCUPIED  # a wall along x = 0
    >>> memory = ObstacleMemory(OccupancyGrid(data, 0.1), "occupied", 0.15, 0.2)
    >>> person = Pedestrians([7], [[1.5, 1.5]], [[0.0, 0.0]], 0.3)
    >>> scan = np.array([[0.05, 1.0], [1.0, 1.0], [1.5, 1.2]])  # wall, box, person
    >>> memory.add(scan, person, t=0.0, memory=3.0)
    >>> memory.points.tolist()
    [[1.0, 1.0]]
    """

    def __init__(
        self,
        grid: OccupancyGrid,
        unknown: UnknownPolicy,
        known_tolerance: float,
        people_margin: float,
    ) -> None:
        self.grid = grid
        self.known_tolerance = known_tolerance
        self.people_margin = people_margin
        # Distance from each cell to the map's walls tells mapped from unmapped scan points.
        self._clearance = grid.clearance(unknown, border_is_obstacle=False)
        self.clear()

    def clear(self) -> None:
        """Forget every point."""
        self.points: NDArray[np.float64] = np.zeros((0, 2))
        self.times: NDArray[np.float64] = np.zeros(0)

    def unmapped(self, points: NDArray, people: Pedestrians | None) -> NDArray[np.float64]:
        """Scan points the static map does not explain and that are not tracked people."""
        if len(points) == 0:
            return points
        cells = self.grid.world_to_cell(points)
        inside = self.grid.cells_in_bounds(cells)
        clearance = np.zeros(len(points))
        clearance[inside] = self._clearance[cells[inside, 1], cells[inside, 0]]
        keep = inside & (clearance > self.known_tolerance)
        if people is not None and len(people):
            d = np.linalg.norm(points[:, None, :] - people.positions[None, :, :], axis=2)
            keep &= ~(d <= people.radii[None, :] + self.people_margin).any(axis=1)
        return points[keep]

    def add(self, points: NDArray, people: Pedestrians | None, t: float, memory: float) -> None:
        """Remember the unmapped ``points`` seen at ``t``; forget those older than ``memory`` s."""
        pts = self.unmapped(points, people)
        keep = self.times >= t - memory
        self.points = np.vstack([self.points[keep], pts])
        self.times = np.concatenate([self.times[keep], np.full(len(pts), t)])
