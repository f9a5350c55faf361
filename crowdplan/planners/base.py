"""Planner interface: :class:`Problem` in, :class:`PlanResult` out, and the registry.

A planner is any object with a ``name`` and a ``plan(problem) -> PlanResult``
method; planners are registered by name with :func:`register_planner` (in the one
registry, :data:`crowdplan.core.plugins.PLANNERS`) and built with
:func:`make_planner`, so the CLI and benchmark code never branch on planner
names.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crowdplan.core import (
    GoalOccupied,
    GoalOutsideMapBounds,
    InvalidArgument,
    StartOccupied,
    StartOutsideMapBounds,
    shown,
)
from crowdplan.core.fields import integer, positive, validate
from crowdplan.core.plugins import PLANNERS
from crowdplan.maps.grid import OccupancyGrid, UnknownPolicy

__all__ = [
    "CostBreakdown",
    "PlanResult",
    "PlanStats",
    "PlanTree",
    "Planner",
    "Problem",
    "available_planners",
    "corner_waypoints",
    "make_planner",
    "planner_config_type",
    "register_planner",
    "resample_path",
]


def _pose(value: ArrayLike, what: str) -> NDArray[np.float64]:
    pose = np.asarray(value, dtype=np.float64).reshape(-1)
    if pose.shape[0] not in (2, 3) or not np.all(np.isfinite(pose)):
        raise InvalidArgument(
            f"{what} must be (x, y) or (x, y, yaw) finite numbers, got {shown(value)}"
        )
    pose.setflags(write=False)
    return pose


@dataclass(frozen=True, eq=False)
class Problem:
    """One planning query.

    Parameters
    ----------
    grid : OccupancyGrid
        The static map.
    start, goal : array_like
        ``(x, y)`` or ``(x, y, yaw)`` in the map frame (metres, radians).
    robot_radius : float
        Radius of the disc that bounds the robot, metres. The grid is
        inflated by it.
    footprint : array_like, optional
        Polygon vertices (M, 2) in the robot frame, for planners that check
        the footprint itself; the disc of ``robot_radius`` must contain it.
    cost : ndarray, optional
        Extra traversal cost per metre travelled through each cell, shape
        ``grid.shape``, finite and ``>= 0`` (0 means no extra cost). A crowd
        density or proxemic layer composed by ``crowdplan.costmaps``.
    unknown : {"occupied", "free"}
        How unknown cells are treated.
    seed : int
        Seed of the planner's own random generator (sampling planners).
    time_limit : float, optional
        Wall-clock budget in seconds.
    max_iterations : int, optional
        Iteration budget (planner-specific meaning).
    """

    grid: OccupancyGrid
    start: NDArray[np.float64]
    goal: NDArray[np.float64]
    robot_radius: float = 0.0
    footprint: NDArray[np.float64] | None = None
    cost: NDArray[np.float64] | None = None
    unknown: UnknownPolicy = "occupied"
    seed: int = 0
    time_limit: float | None = positive(None, none=True, finite=False, unit="seconds")
    max_iterations: int | None = integer(None, ge=1, none=True)

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", _pose(self.start, "start"))
        object.__setattr__(self, "goal", _pose(self.goal, "goal"))
        radius = float(self.robot_radius)
        if not np.isfinite(radius) or radius < 0:
            raise InvalidArgument(f"robot_radius must be >= 0, got {shown(self.robot_radius)}")
        object.__setattr__(self, "robot_radius", radius)
        if self.footprint is not None:
            fp = np.array(self.footprint, dtype=np.float64)
            if fp.ndim != 2 or fp.shape[1] != 2 or fp.shape[0] < 3:
                raise InvalidArgument(f"footprint must be (M >= 3, 2) vertices, got {fp.shape}")
            fp.setflags(write=False)
            object.__setattr__(self, "footprint", fp)
        if self.cost is not None:
            cost = np.array(self.cost, dtype=np.float64)
            if cost.shape != self.grid.shape:
                raise InvalidArgument(
                    f"cost layer has shape {cost.shape}, the map {self.grid.shape}"
                )
            if not np.all(np.isfinite(cost)) or np.any(cost < 0):
                raise InvalidArgument("cost layer values must be finite and >= 0")
            cost.setflags(write=False)
            object.__setattr__(self, "cost", cost)
        validate(self)

    def blocked(self) -> NDArray[np.bool_]:
        """Cells the robot's centre may not occupy: the grid inflated by the radius."""
        return self.grid.inflated_mask(self.robot_radius, self.unknown)

    def check_endpoints(self) -> None:
        """Raise the Nav2-named error if the start or goal is outside or in collision."""
        for pose, outside, occupied, what in (
            (self.start, StartOutsideMapBounds, StartOccupied, "start"),
            (self.goal, GoalOutsideMapBounds, GoalOccupied, "goal"),
        ):
            xy = pose[:2]
            where = f"{what} ({xy[0]:g}, {xy[1]:g})"
            if not self.grid.contains(xy)[0]:
                xmin, ymin, xmax, ymax = self.grid.bounds()
                raise outside(
                    f"{where} is outside map {self.grid.name or ''} "
                    f"[{xmin:g}, {xmax:g}] x [{ymin:g}, {ymax:g}]".replace("  ", " ")
                )
            if not self.grid.is_free(xy, self.robot_radius, self.unknown)[0]:
                ix, iy = self.grid.world_to_cell(xy)[0]
                value = int(self.grid.data[iy, ix])
                state = "unknown" if value < 0 else ("occupied" if value >= 100 else "free")
                raise occupied(
                    f"{where} is in collision for robot radius {self.robot_radius:g} m "
                    f"(cell ({ix}, {iy}) is {state}, value {value}) on map {self.grid.name}"
                )


@dataclass(frozen=True)
class CostBreakdown:
    """Cost of a path split into its parts; ``total`` is what the planner minimised."""

    length: float
    crowd: float = 0.0
    prediction: float = 0.0
    proxemic: float = 0.0
    total: float = float("nan")

    def __post_init__(self) -> None:
        if np.isnan(self.total):
            parts = self.length + self.crowd + self.prediction + self.proxemic
            object.__setattr__(self, "total", float(parts))


@dataclass(frozen=True)
class PlanStats:
    """How the planner got its result."""

    planner: str
    time_s: float
    iterations: int = 0
    expansions: int = 0
    tree_size: int = 0
    seed: int = 0
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class PlanTree:
    """The graph a planner searched (tree or roadmap), in the map frame, for plots.

    Planners that record it put it in ``stats.extra["tree"]`` when asked (for
    example ``record_tree=True`` of the OMPL and RRT*-MP configurations).

    Parameters
    ----------
    vertices : array_like
        Vertex positions (N, 2), metres.
    edges : array_like
        Vertex index pairs (M, 2) of the edges (parent, child for trees).
    curves : array_like, optional
        The shape of each edge as a polyline (M, K, 2), for planners whose
        edges are not straight (motion primitives); straight segments if None.

    Examples
    --------
    >>> tree = PlanTree([[0, 0], [1, 0], [1, 1]], [[0, 1], [1, 2]])
    >>> tree.n_vertices, tree.n_edges
    (3, 2)
    >>> tree.segments().tolist()
    [[[0.0, 0.0], [1.0, 0.0]], [[1.0, 0.0], [1.0, 1.0]]]
    >>> PlanTree([[0, 0]], [[0, 1]])
    Traceback (most recent call last):
    ...
    crowdplan.core.InvalidArgument: tree edges must index its 1 vertices
    """

    vertices: NDArray[np.float64]
    edges: NDArray[np.int64]
    curves: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        vertices = np.array(self.vertices, dtype=np.float64).reshape(-1, 2)
        edges = np.array(self.edges, dtype=np.int64).reshape(-1, 2)
        if edges.size and (edges.min() < 0 or edges.max() >= len(vertices)):
            raise InvalidArgument(f"tree edges must index its {len(vertices)} vertices")
        arrays = {"vertices": vertices, "edges": edges}
        if self.curves is not None:
            curves = np.array(self.curves, dtype=np.float64)
            if curves.ndim != 3 or curves.shape[0] != len(edges) or curves.shape[2] != 2:
                raise InvalidArgument(
                    f"tree curves must be ({len(edges)}, K, 2), got {curves.shape}"
                )
            arrays["curves"] = curves
        for name, arr in arrays.items():
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def n_vertices(self) -> int:
        """Number of vertices."""
        return len(self.vertices)

    @property
    def n_edges(self) -> int:
        """Number of edges."""
        return len(self.edges)

    def segments(self) -> NDArray[np.float64]:
        """Every edge as a polyline, (M, K, 2): ``curves``, or the two end vertices."""
        if self.curves is not None:
            return self.curves
        return self.vertices[self.edges]


@dataclass(frozen=True, eq=False)
class PlanResult:
    """A planned path as arrays, with its cost parts and statistics.

    ``positions`` is (N, 2) in metres; ``yaw`` and ``time`` are (N,) or None.
    """

    positions: NDArray[np.float64]
    cost: CostBreakdown
    stats: PlanStats
    yaw: NDArray[np.float64] | None = None
    time: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        for name in ("positions", "yaw", "time"):
            value = getattr(self, name)
            if value is not None:
                arr = np.array(value, dtype=np.float64)
                arr.setflags(write=False)
                object.__setattr__(self, name, arr)

    @property
    def length(self) -> float:
        """Euclidean length of the polyline, metres."""
        return float(np.linalg.norm(np.diff(self.positions, axis=0), axis=1).sum())

    def waypoints(self, spacing: float = 1.0, include_start: bool = False) -> NDArray[np.float64]:
        """Intermediate goals at most ``spacing`` metres apart, keeping every corner of the path.

        The tracker's rule (:func:`corner_waypoints`, which the navigator uses
        too): each segment is cut into ``ceil(length / spacing)`` equal parts,
        so no corner is replaced by a chord that could pass closer to a wall
        than the planner allowed. The last waypoint is the goal.

        Examples
        --------
        >>> result = PlanResult(
        ...     [[0, 0], [1.5, 0], [1.5, 1]], CostBreakdown(length=2.5), PlanStats("demo", 0.0)
        ... )
        >>> result.waypoints(1.0).tolist()
        [[0.75, 0.0], [1.5, 0.0], [1.5, 1.0]]
        """
        points = corner_waypoints(self.positions, spacing)
        return points if include_start else points[1:]

    def to_dict(self, include_path: bool = True) -> dict[str, Any]:
        """A JSON-ready summary (``status``, cost parts, statistics, path)."""
        out: dict[str, Any] = {
            "status": "ok",
            "planner": self.stats.planner,
            "length": self.length,
            "cost": dataclasses.asdict(self.cost),
            "stats": dataclasses.asdict(self.stats),
            "n_poses": len(self.positions),
        }
        if include_path:
            cols = [self.positions]
            cols += [c[:, None] for c in (self.yaw, self.time) if c is not None]
            out["path_columns"] = ["x", "y"] + [
                n for n, c in (("yaw", self.yaw), ("t", self.time)) if c is not None
            ]
            out["path"] = np.hstack(cols).tolist()
        return out


def corner_waypoints(path: NDArray, spacing: float) -> NDArray[np.float64]:
    """The waypoint rule: points at most ``spacing`` apart that keep every vertex of ``path``.

    Each segment is split into ``ceil(length / spacing)`` equal parts.  Unlike
    an even resampling of the whole polyline, no corner is replaced by a chord:
    the planner cleared its path for the robot's radius, and a chord across a
    corner can pass closer to the wall than that.  Repeated vertices are merged.

    Examples
    --------
    >>> corner_waypoints(np.array([[0.0, 0.0], [1.5, 0.0], [1.5, 1.0]]), 1.0).tolist()
    [[0.0, 0.0], [0.75, 0.0], [1.5, 0.0], [1.5, 1.0]]
    """
    pts = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    if not spacing > 0:
        raise InvalidArgument(f"waypoint spacing must be > 0, got {shown(spacing)}")
    keep = np.concatenate(([True], np.hypot(*np.diff(pts, axis=0).T) > 1e-9))
    pts = pts[keep]
    out = [pts[:1]]
    for a, b in itertools.pairwise(pts):
        n = max(1, math.ceil(float(np.hypot(*(b - a))) / spacing - 1e-9))
        f = np.arange(1, n + 1)[:, None] / n
        out.append(a + f * (b - a))
    return np.vstack(out)


def resample_path(
    positions: ArrayLike, spacing: float = 1.0, include_start: bool = False
) -> NDArray[np.float64]:
    """Points at equal arc-length steps close to ``spacing`` along a polyline (N, 2).

    An even resampling for sampling costs along a path; it replaces corners by
    chords, so waypoints for a tracker come from :func:`corner_waypoints`.

    Examples
    --------
    >>> resample_path([[0, 0], [3, 0]], spacing=1.0)
    array([[1., 0.],
           [2., 0.],
           [3., 0.]])
    """
    pts = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    if not spacing > 0:
        raise InvalidArgument(f"waypoint spacing must be > 0, got {shown(spacing)}")
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    total = s[-1]
    if total == 0.0:
        return pts[-1:].copy()
    n = max(1, round(total / spacing))
    targets = np.linspace(0.0, total, n + 1)
    if not include_start:
        targets = targets[1:]
    out = np.column_stack([np.interp(targets, s, pts[:, 0]), np.interp(targets, s, pts[:, 1])])
    out[-1] = pts[-1]
    return out


@runtime_checkable
class Planner(Protocol):
    """What every planner provides."""

    name: str

    def plan(self, problem: Problem) -> PlanResult:
        """Solve ``problem`` or raise a :class:`crowdplan.core.PlanningError`."""
        ...


def register_planner(
    name: str, config_type: type | None = None, summary: str = ""
) -> Callable[[Callable[..., Planner]], Callable[..., Planner]]:
    """Class decorator: make a planner constructible by ``name``.

    The factory is called as ``factory(config)`` with an instance of
    ``config_type`` (a frozen dataclass), or with no argument when there is none.
    A built-in planner also gets one line in :mod:`crowdplan.core.plugins`; a
    third-party one an entry point in the ``crowdplan.planners`` group.
    """
    return PLANNERS.register(name, config_type=config_type, summary=summary)


def available_planners() -> dict[str, str]:
    """Registered planner names with a one-line summary each (imports every planner)."""
    entries = sorted(PLANNERS.entries(), key=lambda e: e.name)
    return {e.name: e.summary.splitlines()[0] if e.summary else "" for e in entries}


def planner_config_type(name: str) -> type | None:
    """The configuration dataclass of planner ``name`` (None if it takes none)."""
    return PLANNERS.get(name).config_type


def make_planner(name: str, **config: Any) -> Planner:
    """Build the planner registered as ``name`` with configuration fields ``config``.

    Only the planner's own module is imported (``"astar"`` does not load OMPL).

    Raises
    ------
    InvalidPlanner
        If no planner has that name.
    InvalidArgument
        If a configuration field does not exist or has a bad value.
    """
    return PLANNERS.make(name, **config)
