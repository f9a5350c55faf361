"""The navigator: a planner and a tracker behind one call per control cycle.

Navigation code (and :mod:`crowdplan.sim`, which drives the very same object)
calls :meth:`Navigator.step` once per control period with the robot's pose, the
latest laser scans, tracked people or ceiling-camera counts, and the time. The
navigator

1. turns the scans into world points and convex obstacles
   (:func:`crowdplan.tracking.obstacles.extract_obstacles`: the line segments
   of each scan's clusters by default, or each cluster's convex hull), which
   go to the tracker as half-plane constraints;
2. remembers the scan points that the map does not explain (farther than
   ``known_tolerance`` from every mapped obstacle and, when people are given,
   outside every person's disc plus ``people_margin``) for ``obstacle_memory``
   seconds, so replanning can route around unmapped obstacles;
3. replans when its policy says so (below), on the static map plus the
   remembered points, with the people's proxemic cost and the crowd density
   as the planner's cost layer when their weights are set;
4. asks the tracker for the command and returns it with what happened.

Replanning policy (:class:`NavigatorConfig`)
--------------------------------------------
``"start"``
    The first call after :meth:`Navigator.set_goal` plans (always).
``"period"``
    Every ``replan_period`` seconds, if set.
``"blocked"``
    The next ``blocked_lookahead`` metres of the path pass within the
    planning radius (less one cell) of a remembered unmapped point.
``"people_cost"``
    The people's cost along the rest of the path (mean proxemic cost at points
    0.25 m apart, times ``people_weight``, plus the crowd density times
    ``density_weight``) has grown by more than ``people_cost_change`` since the
    path was planned.

Apart from ``"start"``, replans are at least ``min_replan_interval`` apart. A
failed replan (no path, goal blocked) keeps the current path and is reported
in :attr:`NavigatorOutput.replan_error`; the first plan failing raises. A start
inside the inflated obstacles (the chair may pass closer than the planning
radius, which includes a margin) is moved to the nearest free cell within
``start_snap`` metres before planning.

Examples
--------
>>> import numpy as np
>>> from crowdplan.maps.grid import OccupancyGrid
>>> from crowdplan.tracking import PurePursuit
>>> grid = OccupancyGrid(np.zeros((60, 100), np.int8), 0.1)  # an empty 10 m x 6 m room
>>> nav = Navigator(grid, PurePursuit(), "astar", NavigatorConfig(robot_radius=0.4))
>>> nav.set_goal((8.0, 3.0))
>>> out = nav.step((1.0, 3.0, 0.0), t=0.0)
>>> out.replanned, out.replan_reason, out.command.status
(True, 'start', 'tracking')
>>> out.waypoints[-1].tolist()
[8.0, 3.0]
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crowdplan.core import InvalidArgument, PlanningError
from crowdplan.costmaps.density import CameraLayout, CrowdDensityMap
from crowdplan.costmaps.proxemics import proxemic_cost, proxemic_layer
from crowdplan.humans.state import Pedestrians
from crowdplan.maps.grid import OCCUPIED, OccupancyGrid, UnknownPolicy
from crowdplan.planners.base import Planner, PlanResult, Problem, make_planner, resample_path
from crowdplan.tracking.base import Command, Tracker
from crowdplan.tracking.obstacles import extract_obstacles, polyline_segments, scan_to_points

__all__ = ["Navigator", "NavigatorConfig", "NavigatorOutput", "scan_segments"]

_COST_SAMPLE = 0.25  # m between the path points where the people's cost is evaluated


@dataclass(frozen=True)
class NavigatorConfig:
    """How the navigator plans and when it replans (see the module notes).

    Parameters
    ----------
    robot_radius : float
        Radius the map is inflated by for planning, m (the chair's radius plus
        a safety margin).
    waypoint_spacing : float
        Distance between the intermediate goals handed to the tracker, m.
    replan_period : float or None
        Replan every this many seconds; None never replans on a timer.
    replan_when_blocked : bool
        Replan when unmapped obstacles block the path ahead.
    blocked_lookahead : float
        How far ahead along the path the blocked test looks, m.
    replan_people_cost : bool
        Replan when the people's cost along the path grows by ``people_cost_change``.
    people_cost_change : float
        Threshold of the ``"people_cost"`` trigger (cost per metre).
    people_weight, density_weight : float
        Weights of the proxemic layer and the crowd-density layer in the
        planner's cost (extra cost per metre); 0 leaves them out.
    min_replan_interval : float
        Least time between two replans (except the first plan), s.
    obstacle_memory : float
        How long an unmapped scan point is remembered, s.
    known_tolerance : float
        Scan points within this distance of a mapped obstacle cell centre are
        the map's own walls, m.
    people_margin : float
        Scan points within a tracked person's radius plus this are that
        person, not an obstacle, m.
    start_snap : float
        Farthest a start inside the inflated obstacles is moved to free space, m.
    unknown : {"occupied", "free"}
        Unknown-cell policy of planning.
    planner_time_limit : float or None
        Budget of each planning call, s.
    seed : int
        Seed handed to the planner (sampling planners).
    obstacle_model : {"segments", "clusters"}
        How scans become convex obstacles, both by
        :func:`crowdplan.tracking.obstacles.extract_obstacles`: ``"segments"``
        (default; per scan, each cluster split into its Douglas-Peucker
        segments, each segment an obstacle) or ``"clusters"`` (one convex
        hull per cluster of all scans, the source's literal reading, which
        covers free space when a cluster is concave, e.g. the two walls of a
        corner).
    """

    robot_radius: float = 0.6
    waypoint_spacing: float = 1.0
    replan_period: float | None = None
    replan_when_blocked: bool = True
    blocked_lookahead: float = 6.0
    replan_people_cost: bool = False
    people_cost_change: float = 0.2
    people_weight: float = 0.0
    density_weight: float = 0.0
    min_replan_interval: float = 1.0
    obstacle_memory: float = 3.0
    known_tolerance: float = 0.15
    people_margin: float = 0.2
    start_snap: float = 1.0
    unknown: UnknownPolicy = "occupied"
    planner_time_limit: float | None = None
    seed: int = 0
    obstacle_model: Literal["segments", "clusters"] = "segments"

    def __post_init__(self) -> None:
        positive = ("robot_radius", "waypoint_spacing", "blocked_lookahead", "obstacle_memory")
        for name in positive:
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InvalidArgument(f"NavigatorConfig.{name} must be > 0, got {value!r}")
        non_negative = (
            "people_cost_change",
            "people_weight",
            "density_weight",
            "min_replan_interval",
            "known_tolerance",
            "people_margin",
            "start_snap",
        )
        for name in non_negative:
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise InvalidArgument(f"NavigatorConfig.{name} must be >= 0, got {value!r}")
        if self.obstacle_model not in ("segments", "clusters"):
            raise InvalidArgument(
                f"obstacle_model must be 'segments' or 'clusters', got {self.obstacle_model!r}"
            )
        if self.replan_period is not None and not self.replan_period > 0:
            raise InvalidArgument(f"replan_period must be > 0 s or None, got {self.replan_period}")
        if self.replan_people_cost and self.people_weight == 0 and self.density_weight == 0:
            raise InvalidArgument(
                "replan_people_cost needs people_weight or density_weight > 0: "
                "otherwise replanning cannot change the path"
            )


@dataclass(frozen=True, eq=False)
class NavigatorOutput:
    """What one :meth:`Navigator.step` did.

    Attributes
    ----------
    command : Command
        The tracker's command (velocities, joystick, status, diagnostics).
    replanned : bool
        Whether this step planned a new path.
    replan_reason : str or None
        ``"start"``, ``"period"``, ``"blocked"`` or ``"people_cost"``.
    replan_error : str or None
        Why a replan failed (the old path was kept).
    path : ndarray (N, 2)
        The current planned path.
    waypoints : ndarray (M, 2)
        The intermediate goals given to the tracker.
    obstacles : tuple of ndarray
        Convex obstacles (K, 2) extracted from this step's scans.
    scan_points : ndarray (P, 2)
        This step's scan returns in the world frame.
    plan : PlanResult or None
        The planner's result for the current path.
    """

    command: Command
    replanned: bool
    replan_reason: str | None
    replan_error: str | None
    path: NDArray[np.float64]
    waypoints: NDArray[np.float64]
    obstacles: tuple[NDArray[np.float64], ...]
    scan_points: NDArray[np.float64]
    plan: PlanResult | None


@dataclass
class _Memory:
    """Unmapped scan points and when they were last seen."""

    points: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)))
    times: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))

    def add(self, pts: NDArray[np.float64], t: float, memory: float) -> None:
        keep = self.times >= t - memory
        self.points = np.vstack([self.points[keep], pts])
        self.times = np.concatenate([self.times[keep], np.full(len(pts), t)])


class Navigator:
    """A planner and a tracker behind one call per control cycle (module notes).

    Parameters
    ----------
    grid : OccupancyGrid
        The static map the planner plans on.
    tracker : Tracker
        The path follower (e.g. :class:`crowdplan.tracking.WheelchairMPC`).
    planner : str or Planner
        A registered planner name (built with ``planner_options``) or a planner.
    config : NavigatorConfig, optional
        Planning radius, spacing and replanning policy.
    planner_options : mapping, optional
        Options for :func:`crowdplan.planners.make_planner` when ``planner`` is a name.
    cameras : CameraLayout, optional
        Ceiling cameras whose counts :meth:`step` accepts (``camera_counts``).
    density_window : int
        Frames the crowd-density map averages.
    """

    def __init__(
        self,
        grid: OccupancyGrid,
        tracker: Tracker,
        planner: str | Planner = "astar",
        config: NavigatorConfig | None = None,
        *,
        planner_options: Mapping[str, Any] | None = None,
        cameras: CameraLayout | None = None,
        density_window: int = 10,
    ) -> None:
        if not isinstance(grid, OccupancyGrid):
            raise InvalidArgument(f"grid must be an OccupancyGrid, got {type(grid).__name__}")
        for method in ("set_path", "step", "reset"):
            if not callable(getattr(tracker, method, None)):
                raise InvalidArgument(f"tracker {tracker!r} has no {method}() method")
        self.grid = grid
        self.tracker = tracker
        self.config = config or NavigatorConfig()
        if isinstance(planner, str):
            self.planner = make_planner(planner, **dict(planner_options or {}))
        elif planner_options:
            raise InvalidArgument("planner_options are only for a planner given by name")
        elif not callable(getattr(planner, "plan", None)):
            raise InvalidArgument(f"planner {planner!r} has no plan() method")
        else:
            self.planner = planner
        self.density = CrowdDensityMap(cameras, density_window) if cameras is not None else None
        # Distance from each cell to the map's walls tells mapped from unmapped scan points.
        self._map_clearance = grid.clearance(self.config.unknown, border_is_obstacle=False)
        self.goal: NDArray[np.float64] | None = None
        self._clear_plan()

    # ------------------------------------------------------------ public
    def set_goal(self, goal: ArrayLike) -> None:
        """Set a new goal ``(x, y)`` or ``(x, y, yaw)``; the next :meth:`step` plans."""
        g = np.asarray(goal, dtype=np.float64).reshape(-1)
        if g.shape[0] not in (2, 3) or not np.all(np.isfinite(g)):
            raise InvalidArgument(
                f"goal must be (x, y) or (x, y, yaw) finite numbers, got {goal!r}"
            )
        self.goal = g
        self.tracker.reset()
        self._clear_plan()

    @property
    def path(self) -> NDArray[np.float64] | None:
        """The current planned path (N, 2), or None before the first plan."""
        return self._path

    @property
    def waypoints(self) -> NDArray[np.float64] | None:
        """The intermediate goals the tracker follows, or None before the first plan."""
        return self._waypoints

    @property
    def done(self) -> bool:
        """Whether the tracker has reached the goal."""
        return self._path is not None and bool(self.tracker.done)

    @property
    def replans(self) -> int:
        """How many plans were made since :meth:`set_goal` (the first one included)."""
        return self._n_plans

    def step(
        self,
        pose: ArrayLike,
        t: float,
        scans: Sequence[tuple[ArrayLike, ArrayLike, ArrayLike]] = (),
        people: Pedestrians | None = None,
        camera_counts: ArrayLike | None = None,
    ) -> NavigatorOutput:
        """One control cycle: perceive, replan if due, track.

        Parameters
        ----------
        pose : array_like
            ``(x, y, theta)`` or ``(x, y, theta, v, w)`` of the axle centre.
        t : float
            Time, s (monotonic).
        scans : sequence of (ranges, angles, sensor_pose)
            Laser scans: ranges (B,) m (``inf`` or NaN = no return), beam
            angles (B,) rad in the sensor frame, sensor pose ``(x, y, yaw)``.
        people : Pedestrians, optional
            Tracked people (positions, velocities, radii).
        camera_counts : array_like, optional
            People counted by each camera of ``cameras`` in this frame.

        Raises
        ------
        InvalidArgument
            No goal set, bad pose, scans or counts.
        PlanningError
            The first plan for the goal failed (start or goal blocked, no path).
        """
        if self.goal is None:
            raise InvalidArgument("no goal: call set_goal(goal) before step()")
        state = np.asarray(pose, dtype=np.float64).reshape(-1)
        if state.shape[0] not in (3, 5) or not np.all(np.isfinite(state)):
            raise InvalidArgument(f"pose must be (x, y, theta[, v, w]) finite, got {pose!r}")
        t = float(t)
        if people is not None and not isinstance(people, Pedestrians):
            raise InvalidArgument(f"people must be Pedestrians, got {type(people).__name__}")
        if camera_counts is not None:
            if self.density is None:
                raise InvalidArgument("camera_counts given but the navigator has no cameras")
            self.density.add_counts(camera_counts)
        points, obstacles = _perceive(scans, self.config.obstacle_model)
        self._memory.add(self._unmapped(points, people), t, self.config.obstacle_memory)

        reason = self._replan_reason(state, t, people)
        error = None
        if reason is not None:
            error = self._replan(state, t, people, reason)
        command = self.tracker.step(state, t, obstacles)
        assert self._path is not None and self._waypoints is not None
        return NavigatorOutput(
            command=command,
            replanned=reason is not None and error is None,
            replan_reason=reason,
            replan_error=error,
            path=self._path,
            waypoints=self._waypoints,
            obstacles=tuple(obstacles),
            scan_points=points,
            plan=self._plan,
        )

    # ----------------------------------------------------------- private
    def _clear_plan(self) -> None:
        self._path: NDArray[np.float64] | None = None
        self._waypoints: NDArray[np.float64] | None = None
        self._plan: PlanResult | None = None
        self._plan_time = -np.inf
        self._plan_cost = 0.0
        self._progress = 0.0
        self._n_plans = 0
        self._memory = _Memory()

    def _unmapped(self, points: NDArray, people: Pedestrians | None) -> NDArray[np.float64]:
        """Scan points the static map does not explain and that are not tracked people."""
        if len(points) == 0:
            return points
        cells = self.grid.world_to_cell(points)
        inside = self.grid.cells_in_bounds(cells)
        clearance = np.zeros(len(points))
        clearance[inside] = self._map_clearance[cells[inside, 1], cells[inside, 0]]
        keep = inside & (clearance > self.config.known_tolerance)
        if people is not None and len(people):
            d = np.linalg.norm(points[:, None, :] - people.positions[None, :, :], axis=2)
            keep &= ~(d <= people.radii[None, :] + self.config.people_margin).any(axis=1)
        return points[keep]

    def _replan_reason(self, state: NDArray, t: float, people: Pedestrians | None) -> str | None:
        cfg = self.config
        if self._path is None:
            return "start"
        if t - self._plan_time < cfg.min_replan_interval:
            return None
        if cfg.replan_period is not None and t - self._plan_time >= cfg.replan_period - 1e-9:
            return "period"
        ahead = self._path_ahead(state[:2])
        if cfg.replan_when_blocked and self._blocked(ahead):
            return "blocked"
        if cfg.replan_people_cost:
            if self._people_cost(ahead, people) - self._plan_cost > cfg.people_cost_change:
                return "people_cost"
        return None

    def _path_ahead(self, xy: NDArray) -> NDArray[np.float64]:
        """The next ``blocked_lookahead`` metres of the path from the robot's progress."""
        assert self._path is not None
        pts = self._path
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        if len(pts) > 1:
            a, ab = pts[:-1], np.diff(pts, axis=0)
            lam = np.clip(((xy - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-18), 0, 1)
            dist = np.linalg.norm(a + lam[:, None] * ab - xy, axis=1)
            # Progress never goes back, so a path that doubles back is not cut short.
            self._progress = max(self._progress, float((s[:-1] + lam * seg)[np.argmin(dist)]))
        s0 = self._progress
        s1 = min(s0 + self.config.blocked_lookahead, s[-1])
        arc = np.concatenate([[s0], s[(s > s0) & (s < s1)], [s1]])
        return np.column_stack([np.interp(arc, s, pts[:, 0]), np.interp(arc, s, pts[:, 1])])

    def _blocked(self, ahead: NDArray) -> bool:
        pts = self._memory.points
        if len(pts) == 0 or len(ahead) < 2:
            return False
        a, ab = ahead[:-1], np.diff(ahead, axis=0)
        rel = pts[:, None, :] - a[None, :, :]
        lam = np.clip((rel * ab).sum(2) / np.maximum((ab * ab).sum(1), 1e-18), 0, 1)
        d = np.linalg.norm(rel - lam[..., None] * ab, axis=2).min(axis=1)
        # One cell of slack: the new plan keeps cell centres, not points, at the radius.
        return bool((d < self.config.robot_radius - self.grid.resolution).any())

    def _people_cost(self, ahead: NDArray, people: Pedestrians | None) -> float:
        """Mean people's cost per metre along the path ahead (proxemic and density)."""
        if len(ahead) < 2:
            return 0.0
        samples = resample_path(ahead, _COST_SAMPLE, include_start=True)
        cost = np.zeros(len(samples))
        if self.config.people_weight > 0 and people is not None and len(people):
            cost += self.config.people_weight * proxemic_cost(
                samples, people.positions, people.velocities
            )
        if self.config.density_weight > 0 and self.density is not None:
            cells = self.grid.world_to_cell(samples)
            ok = self.grid.cells_in_bounds(cells)
            layer = self.density.probabilities()
            cost[ok] += self.config.density_weight * layer[cells[ok, 1], cells[ok, 0]]
        return float(cost.mean())

    def _cost_layer(self, people: Pedestrians | None) -> NDArray[np.float64] | None:
        cfg = self.config
        layer = np.zeros(self.grid.shape)
        if cfg.people_weight > 0 and people is not None and len(people):
            layer += cfg.people_weight * proxemic_layer(
                self.grid, people.positions, people.velocities
            )
        if cfg.density_weight > 0 and self.density is not None:
            layer += cfg.density_weight * self.density.probabilities()
        return layer if layer.any() else None

    def _planning_grid(self) -> OccupancyGrid:
        """The static map with the remembered unmapped points marked occupied."""
        pts = self._memory.points
        if len(pts) == 0:
            return self.grid
        cells = self.grid.world_to_cell(pts)
        cells = cells[self.grid.cells_in_bounds(cells)]
        data = self.grid.data.copy()
        data[cells[:, 1], cells[:, 0]] = OCCUPIED
        return self.grid.replace(data=data, name=f"{self.grid.name} + scans")

    def _replan(
        self, state: NDArray, t: float, people: Pedestrians | None, reason: str
    ) -> str | None:
        """Plan from the robot to the goal; None on success, the error text on a kept path."""
        assert self.goal is not None
        grid = self._planning_grid()
        start = _snap_start(grid, state[:3], self.config)
        problem = Problem(
            grid,
            start,
            self.goal,
            robot_radius=self.config.robot_radius,
            cost=self._cost_layer(people),
            unknown=self.config.unknown,
            seed=self.config.seed,
            time_limit=self.config.planner_time_limit,
        )
        try:
            result = self.planner.plan(problem)
        except PlanningError as exc:
            if reason == "start":
                raise
            self._plan_time = t  # do not retry before min_replan_interval
            return f"{type(exc).__name__}: {exc}"
        self._install(result, state, t, people)
        return None

    def _install(
        self, result: PlanResult, state: NDArray, t: float, people: Pedestrians | None
    ) -> None:
        path = np.asarray(result.positions, dtype=np.float64)
        if np.hypot(*(path[0] - state[:2])) > 1e-9:
            path = np.vstack([state[:2], path])  # the snapped start: begin at the robot
        waypoints = corner_waypoints(path, self.config.waypoint_spacing)
        yaw = None
        if len(self.goal) == 3:  # type: ignore[arg-type]
            # Headings along the path, the goal's yaw at the end (the tracker's final heading).
            d = np.diff(waypoints, axis=0)
            yaw = np.concatenate([[state[2]], np.arctan2(d[:, 1], d[:, 0])])
            yaw[-1] = self.goal[2]  # type: ignore[index]
        self.tracker.set_path(waypoints, yaw)
        self._path, self._waypoints, self._plan = path, waypoints, result
        self._plan_time = t
        self._progress = 0.0
        self._n_plans += 1
        self._plan_cost = self._people_cost(self._path_ahead(state[:2]), people)


def corner_waypoints(path: NDArray, spacing: float) -> NDArray[np.float64]:
    """Waypoints about ``spacing`` apart that keep every vertex of ``path`` (N, 2).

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
        raise InvalidArgument(f"waypoint spacing must be > 0, got {spacing!r}")
    keep = np.concatenate(([True], np.hypot(*np.diff(pts, axis=0).T) > 1e-9))
    pts = pts[keep]
    out = [pts[:1]]
    for a, b in itertools.pairwise(pts):
        n = max(1, math.ceil(float(np.hypot(*(b - a))) / spacing - 1e-9))
        f = np.arange(1, n + 1)[:, None] / n
        out.append(a + f * (b - a))
    return np.vstack(out)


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


def _perceive(
    scans: Sequence[tuple[ArrayLike, ArrayLike, ArrayLike]], model: str
) -> tuple[NDArray[np.float64], list[NDArray[np.float64]]]:
    """World points of all scans and the convex obstacles extracted from them."""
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


def _snap_start(grid: OccupancyGrid, pose: NDArray, cfg: NavigatorConfig) -> NDArray[np.float64]:
    """``pose`` itself if free for planning, else the nearest free cell centre within reach."""
    if grid.is_free(pose[:2], cfg.robot_radius, cfg.unknown)[0] or cfg.start_snap == 0:
        return pose
    blocked = grid.inflated_mask(cfg.robot_radius, cfg.unknown)
    k = int(np.ceil(cfg.start_snap / grid.resolution))
    ix, iy = grid.world_to_cell(pose[:2])[0]
    x0, y0 = max(ix - k, 0), max(iy - k, 0)
    window = blocked[y0 : iy + k + 1, x0 : ix + k + 1]
    fy, fx = np.nonzero(~window)
    if fx.size == 0:
        return pose
    centres = grid.cell_to_world(np.column_stack([fx + x0, fy + y0]))
    d = np.linalg.norm(centres - pose[:2], axis=1)
    best = int(np.argmin(d))
    if d[best] > cfg.start_snap:
        return pose
    return np.array([*centres[best], pose[2]])
