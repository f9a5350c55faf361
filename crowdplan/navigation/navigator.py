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
``"stalled"``
    The tracker reports ``stalled`` (an optional attribute; see
    :attr:`crowdplan.tracking.WheelchairMPC.stalled`): it cannot follow the path from here.
``"blocked"``
    The next ``blocked_lookahead`` metres of the path pass within the
    planning radius (less one cell) of a remembered unmapped point.
``"people_cost"``
    The people's cost along the rest of the path (mean proxemic cost at points
    0.25 m apart, times ``people_weight``, plus the crowd density times
    ``density_weight``) has grown by more than ``people_cost_change`` since the
    path was planned.

Apart from ``"start"``, replans are at least ``min_replan_interval`` apart, and
none is made once the chair is within ``final_approach`` metres of the goal or
the tracker reports ``done``: the tracker finishes on the current path. A
replan there would begin at the chair and end at the goal a few millimetres
away, so its last direction (which sets the tracker's final reference of the
point P, ``epsilon`` beyond the goal along it) is arbitrary, often behind a
chair that has overrun the goal by a centimetre; and every new path restarts
the tracker's progress. At 5 Hz (``replan_period=0.2``) the chair then turned
in place on the goal, never at rest long enough to count as arrived, until
the time limit (``social_nav_v4.json``: 44 timeouts of the A* baseline
0.0006-0.043 m from the goal). A failed replan (no path, goal blocked) keeps
the current path and is reported in :attr:`NavigatorOutput.replan_error`; the
first plan failing raises. A start inside the inflated obstacles (the chair
may pass closer than the planning radius, which includes a margin) is moved
to the nearest free cell within ``start_snap`` metres before planning.

People as obstacles (``people_as_obstacles``)
---------------------------------------------
The baseline "A* among inflated people": every planning grid also marks the
cells within each tracked person's radius plus ``people_inflation`` occupied
(the planner then inflates by ``robot_radius``, so the path keeps ``robot_radius
+ person radius + people_inflation`` from each centre). Combine it with
``replan_period=0.2`` and ``min_replan_interval=0.2`` to replan at 5 Hz. A person
standing on the goal makes that replan fail (the path is kept). If the *first*
plan fails with the people in the grid it is retried without them (the first
plan must not fail because somebody stands near the goal at ``t = 0``).

Replanners (RRTX)
-----------------
A planner registered with :func:`register_replanner` (``"rrtx"``:
:class:`crowdplan.planners.rrtx.RRTXReplanner`), or an object with an
``update(robot_state, people, t)`` method, is driven differently: there is no
``plan`` and no replanning policy; the navigator calls ``update`` with the
pose, the tracked people and the time on the first step after
:meth:`Navigator.set_goal` (reason ``"start"``) and then every ``1 / rate``
seconds (reason ``"rate"``; ``rate`` is ``NavigatorConfig.replan_rate``, else
the replanner's own ``replan_rate`` or its config's, else 5 Hz: every control
period of 0.2 s). The returned timed path (``positions`` (N, 2), ``times`` (N,),
``valid``) goes to the tracker as it is, with its times, so the tracker follows
it in time (the replanner may wait for people to pass). A name that is both a
registered planner and a replanner (``"rrtx"``) means the replanner; give
``make_planner("rrtx")`` for the one-shot planner. The ``"rrtx"`` factory plans
the schedule at ``RRTX_PLAN_SPEED`` = 0.5 m/s unless ``v_max`` is given, below
the chair's 0.55 m/s: a chair that falls behind the schedule (acceleration
limits, the point-P offset) can then catch up. At the full 0.55 m/s the chair
was always late, RRTX moved its target node on along the tree (``updateRobot``
counts a node whose time has passed as reached), the robot's edge to it became
too fast to be admissible and the target was searched again, often behind the
chair: the chair dithered and timed out in our trials (before the re-timing and
joining rules). It was 0.4 m/s until session 5: with 20 people that schedule was
too slow (``social_nav_v3.json``: crossing 20 timed out 0.6-4.8 m short of the goal,
head_on 20 with the chair still at the west end when the crowd stopped round it);
on a dev set of those failures 0.5 m/s turned them into successes (module notes of
:mod:`crowdplan.planners.rrtx`, "Plan speed with 20 people"). The factory also sets the
closed-loop rules of the RRTX module notes, "Closed loop among people"
(:data:`RRTX_CLOSED_LOOP`: no fade of the people cost past the prediction horizon,
people's spread capped at 0.5 m, commitment to the previous path unless the new one
is 1 s cheaper, the path joined from the pose with the turn from the chair's heading
priced at 0.5 rad/s, the route also offered at 1.0 and 0.8 of the plan speed, half the
samples on the robot's cone and the nodes out of its reach by more than 1 m deleted, a
repair that would touch a tenth of the tree or more done as one shortest-path search, the
time window widened to 1.5 times the static shortest path at the plan speed when longer);
options given override them.

``valid == False`` (the replanner knows no path to the goal within its horizon,
or the robot's pose is off its tree and cannot be reconnected) is handled by
this rule: the previous valid path is kept for ``invalid_hold`` seconds from
the first invalid update (the tracker goes on following it; the replanner is
still called at its rate); after that, or when there is no previous path, the
tracker is given a one-point path at the chair's position when the hold
began, so it brakes (P is regulated back to where it was: at most its
stopping distance, along the way it came, which was free) and holds there
until an update is valid again. Each invalid update is
reported in :attr:`NavigatorOutput.replan_error`. The first update being
invalid does not raise (a replanner may need a few updates to reach the goal).
Within ``final_approach`` metres of the goal the navigator stops calling the
replanner and gives the tracker the untimed straight leg to the goal once, so
the tracker's own arrival test and final heading finish the run (a timed
path's last time always lies ahead of the clock, so a timed path alone would
never count as arrived); no more updates are made until the next
:meth:`Navigator.set_goal`. The replanner sees the static map only (not the
remembered scan points); the tracker still gets the scans' obstacles.

People observations: ``people`` must be :class:`~crowdplan.humans.state.Pedestrians`
(anything else raises :class:`~crowdplan.core.InvalidArgument`), which itself
refuses NaN or infinite positions and velocities, naming the rows, so a NaN
never reaches a planner. People outside the map are kept: a replanner gets them
as they are (their predicted cost only matters where the chair can be), and
people as obstacles mark only the cells of their discs that lie on the map.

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
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol, runtime_checkable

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

__all__ = [
    "RRTX_CLOSED_LOOP",
    "RRTX_PLAN_SPEED",
    "Navigator",
    "NavigatorConfig",
    "NavigatorOutput",
    "Replanner",
    "ReplannerFactory",
    "TimedPathLike",
    "corner_waypoints",
    "register_replanner",
    "replanner_names",
    "scan_segments",
]

_COST_SAMPLE = 0.25  # m between the path points where the people's cost is evaluated
_DEFAULT_RATE = 5.0  # Hz, a replanner's update rate when nothing else says
#: Top speed the ``"rrtx"`` replanner plans its schedule with unless ``v_max`` is given, m/s.
RRTX_PLAN_SPEED = 0.5
#: :class:`~crowdplan.planners.rrtx.RRTXConfig` fields the ``"rrtx"`` factory sets unless
#: given: the closed-loop rules of the RRTX module notes ("Closed loop among people").
RRTX_CLOSED_LOOP: dict[str, Any] = {
    "space": "xyt",
    "v_max": RRTX_PLAN_SPEED,
    "prediction_fade": math.inf,
    "people_max_std": 0.5,
    "commit_margin": 1.0,
    "join_path": True,
    "join_turn_rate": 0.5,
    "retime_speeds": (1.0, 0.8),
    "cone_bias": 0.5,
    "cone_prune": 1.0,
    "recompute_fraction": 0.1,
    "horizon_slack": 1.5,
}


@runtime_checkable
class TimedPathLike(Protocol):
    """What a replanner's ``update`` returns (e.g. :class:`crowdplan.planners.rrtx.TimedPath`)."""

    positions: NDArray[np.float64]
    times: NDArray[np.float64]
    valid: bool


@runtime_checkable
class Replanner(Protocol):
    """A planner that is called at a fixed rate and repairs its own plan.

    ``update(robot_state, people, t)`` takes the pose ``(x, y, theta[, v, w])``,
    the tracked people (or None) and the time, and returns a timed path from
    the robot to the goal (:class:`TimedPathLike`).
    """

    def update(self, robot_state: ArrayLike, people: Pedestrians | None, t: float) -> Any: ...


#: Makes a replanner for a goal: ``factory(grid, goal_xy, robot_radius, seed=..., **options)``.
ReplannerFactory = Callable[..., Replanner]

_REPLANNERS: dict[str, ReplannerFactory] = {}


def register_replanner(name: str, factory: ReplannerFactory) -> None:
    """Register ``factory`` under ``name``: ``Navigator(grid, tracker, name)`` then replans with it.

    The factory is called at the first step after each :meth:`Navigator.set_goal`
    as ``factory(grid, goal_xy, robot_radius, seed=config.seed, **planner_options)``.

    Examples
    --------
    >>> "rrtx" in replanner_names()
    True
    """
    if not isinstance(name, str) or not name:
        raise InvalidArgument(f"replanner name must be a non-empty string, got {name!r}")
    if not callable(factory):
        raise InvalidArgument(f"replanner factory for {name!r} is not callable: {factory!r}")
    _REPLANNERS[name] = factory


def replanner_names() -> list[str]:
    """Names registered with :func:`register_replanner`."""
    return list(_REPLANNERS)


def _make_rrtx(
    grid: OccupancyGrid, goal: NDArray, robot_radius: float, *, seed: int = 0, **options: Any
) -> Replanner:
    from crowdplan.planners.rrtx import RRTXConfig, RRTXReplanner

    try:
        config = RRTXConfig(**{**RRTX_CLOSED_LOOP, "seed": seed, **options})
    except TypeError as exc:
        raise InvalidArgument(f"planner 'rrtx': {exc}") from None
    return RRTXReplanner(grid, goal, robot_radius, config)


register_replanner("rrtx", _make_rrtx)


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
        person, not an obstacle, m; a tracker with ``set_people`` (the
        wheelchair MPC's fallback QP) gets the people's discs grown by it.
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
    planner_max_iterations : int or None
        Iteration (sample) cap of each planning call (``Problem.max_iterations``);
        a cap rather than a time limit makes sampling planners' closed-loop runs
        independent of the machine's load.
    people_as_obstacles : bool
        Mark each tracked person's disc, grown by ``people_inflation``, occupied in
        the planning grid (module notes).
    people_inflation : float
        Margin added to each person's radius when people are obstacles, m.
    replan_rate : float or None
        Rate of a replanner's ``update`` calls, Hz (None: the replanner's own,
        else 5 Hz).
    invalid_hold : float
        How long the previous path is kept after a replanner's path turned
        invalid before the chair brakes to a hold point, s (module notes).
    timed_tracking : bool
        Hand a replanner's path to the tracker with its times (default); False
        gives its positions only, as corner-keeping waypoints ``waypoint_spacing``
        apart (repeated positions, i.e. waits, merged), followed geometrically.
    final_approach : float
        Distance to the goal within which a replanner is no longer called and
        the tracker gets the straight leg to the goal, and a planner no longer
        replans (the tracker finishes the current path), m (module notes).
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
    planner_max_iterations: int | None = None
    people_as_obstacles: bool = False
    people_inflation: float = 0.2
    replan_rate: float | None = None
    invalid_hold: float = 1.0
    final_approach: float = 0.4
    timed_tracking: bool = True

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
            "people_inflation",
            "invalid_hold",
            "final_approach",
        )
        for name in non_negative:
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise InvalidArgument(f"NavigatorConfig.{name} must be >= 0, got {value!r}")
        if self.obstacle_model not in ("segments", "clusters"):
            raise InvalidArgument(
                f"obstacle_model must be 'segments' or 'clusters', got {self.obstacle_model!r}"
            )
        if self.replan_rate is not None and not (
            np.isfinite(self.replan_rate) and self.replan_rate > 0
        ):
            raise InvalidArgument(f"replan_rate must be > 0 Hz or None, got {self.replan_rate!r}")
        it = self.planner_max_iterations
        if it is not None and (isinstance(it, bool) or not isinstance(it, int) or it < 1):
            raise InvalidArgument(f"planner_max_iterations must be an integer >= 1, got {it!r}")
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
        ``"start"``, ``"period"``, ``"blocked"`` or ``"people_cost"``; with a
        replanner ``"start"`` or ``"rate"``.
    replan_error : str or None
        Why a replan failed (the old path was kept), or why a replanner's path
        was invalid (and what the navigator did: kept the old path or braked).
    path : ndarray (N, 2)
        The current planned path.
    waypoints : ndarray (M, 2)
        The intermediate goals given to the tracker.
    obstacles : tuple of ndarray
        Convex obstacles (K, 2) extracted from this step's scans.
    scan_points : ndarray (P, 2)
        This step's scan returns in the world frame.
    plan : PlanResult or None
        The planner's result for the current path (None with a replanner).
    times : ndarray (N,) or None
        Times of ``path`` (a replanner's timed path), s; None for untimed paths.
    timed_path : object or None
        The replanner's last returned path (valid or not; e.g.
        :class:`crowdplan.planners.rrtx.TimedPath`), None for a planner.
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
    times: NDArray[np.float64] | None = None
    timed_path: Any = None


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
        The path follower (e.g. :class:`crowdplan.tracking.WheelchairMPC`);
        its ``prepare()``, if it has one, is called here.
    planner : str, Planner or Replanner
        A registered replanner name (:func:`replanner_names`, made for each goal
        with ``planner_options``), a registered planner name (built with
        ``planner_options``), a planner (``plan(problem)``) or a replanner
        (``update(robot_state, people, t)``, for its own fixed goal).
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
        planner: str | Planner | Replanner = "astar",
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
        prepare = getattr(tracker, "prepare", None)
        if callable(prepare):
            prepare()  # solver set-ups now, not in the first control cycles
        self.config = config or NavigatorConfig()
        self.planner: Planner | None = None
        self.replanner: Replanner | None = None
        self._replanner_factory: ReplannerFactory | None = None
        self._replanner_options = dict(planner_options or {})
        if isinstance(planner, str) and planner in _REPLANNERS:
            self._replanner_factory = _REPLANNERS[planner]
        elif isinstance(planner, str):
            self.planner = make_planner(planner, **self._replanner_options)
        elif planner_options:
            raise InvalidArgument("planner_options are only for a planner given by name")
        elif callable(getattr(planner, "update", None)):
            self.replanner = planner  # type: ignore[assignment]
        elif not callable(getattr(planner, "plan", None)):
            raise InvalidArgument(f"planner {planner!r} has neither plan() nor update()")
        else:
            self.planner = planner  # type: ignore[assignment]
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
        if self._replanner_factory is None and self.replanner is not None:
            own = getattr(self.replanner, "goal", None)
            if own is not None and not np.allclose(np.asarray(own)[:2], g[:2]):
                raise InvalidArgument(
                    f"goal {g[:2].tolist()} differs from the given replanner's own goal "
                    f"{np.asarray(own)[:2].tolist()}: register a factory to change goals"
                )
        self.goal = g
        self.tracker.reset()
        self._clear_plan()
        if self._replanner_factory is not None:
            self.replanner = None  # made for this goal at the first step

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
        return self._path is not None and not self._holding and bool(self.tracker.done)

    @property
    def is_replanner(self) -> bool:
        """Whether the navigator drives a replanner (``update`` at a rate) instead of a planner."""
        return self._replanner_factory is not None or self.planner is None

    @property
    def rate(self) -> float:
        """Rate of the replanner's ``update`` calls, Hz (module notes)."""
        if self.config.replan_rate is not None:
            return float(self.config.replan_rate)
        for owner in (self.replanner, getattr(self.replanner, "cfg", None)):
            rate = getattr(owner, "replan_rate", None)
            if isinstance(rate, int | float) and rate > 0:
                return float(rate)
        if self._replanner_factory is not None and "replan_rate" in self._replanner_options:
            return float(self._replanner_options["replan_rate"])
        return _DEFAULT_RATE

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

        if self.is_replanner:
            reason = self._update_reason(state, t)
            error = self._update(state, t, people) if reason is not None else None
            replanned = reason is not None and self._last_valid
        else:
            reason = self._replan_reason(state, t, people)
            error = None
            if reason is not None:
                error = self._replan(state, t, people, reason)
            replanned = reason is not None and error is None
        self._hand_people_to_tracker(people)
        command = self.tracker.step(state, t, obstacles)
        assert self._path is not None and self._waypoints is not None
        return NavigatorOutput(
            command=command,
            replanned=replanned,
            replan_reason=reason,
            replan_error=error,
            path=self._path,
            waypoints=self._waypoints,
            obstacles=tuple(obstacles),
            scan_points=points,
            plan=self._plan,
            times=self._times,
            timed_path=self._timed,
        )

    def _hand_people_to_tracker(self, people: Pedestrians | None) -> None:
        """A tracker with ``set_people`` (the wheelchair MPC's fallback QP) gets the
        people's discs grown by ``people_margin`` (the points the memory takes for
        people's, not unmapped obstacles) and their speeds."""
        set_people = getattr(self.tracker, "set_people", None)
        if set_people is None:
            return
        if people is None or not len(people):
            set_people(None)
            return
        grown = people.radii + self.config.people_margin
        set_people(np.column_stack((people.positions, grown)), speeds=people.speeds)

    # ------------------------------------------------------- replanners
    def _update_reason(self, state: NDArray, t: float) -> str | None:
        assert self.goal is not None
        if self._path is None:
            return "start"
        if self._final or (self.tracker.done and not self._holding):
            return None
        if self._near_goal(state):
            self._set_tracker_path(np.vstack([state[:2], self.goal[:2]]), state, None)
            self._times, self._final = None, True
            return None
        if t - self._plan_time >= 1.0 / self.rate - 1e-9:
            return "rate"
        return None

    def _update(self, state: NDArray, t: float, people: Pedestrians | None) -> str | None:
        """Call the replanner and hand its path to the tracker (module notes)."""
        assert self.goal is not None
        if self.replanner is None:
            assert self._replanner_factory is not None
            self.replanner = self._replanner_factory(
                self.grid,
                self.goal[:2].copy(),
                self.config.robot_radius,
                seed=self.config.seed,
                **self._replanner_options,
            )
        result = self.replanner.update(state, people, t)
        self._timed = result
        self._plan_time = t
        if bool(getattr(result, "valid", False)):
            pos = np.asarray(result.positions, dtype=np.float64).reshape(-1, 2)
            times = np.asarray(result.times, dtype=np.float64).reshape(-1)
            if self.config.timed_tracking:
                self._set_tracker_path(pos, state, times)
            else:
                wp = corner_waypoints(pos, self.config.waypoint_spacing)
                self._set_tracker_path(wp, state, None)
                self._path = pos
            self._times = times
            self._n_plans += 1
            self._invalid_since = None
            self._last_valid = True
            return None
        self._last_valid = False
        if self._invalid_since is None:
            self._invalid_since = t
        stats = getattr(result, "stats", None) or {}
        why = f"replanner has no valid path at t = {t:.2f} s"
        notes = [] if stats.get("tree_size") is None else [f"tree of {stats['tree_size']} nodes"]
        if stats.get("reason"):  # e.g. RRTXReplanner.no_path_reason
            notes.append(str(stats["reason"]))
        if notes:
            why += f" ({'; '.join(notes)})"
        if self._path is not None and not self._holding:
            if t - self._invalid_since < self.config.invalid_hold - 1e-9:
                return f"{why}: kept the previous path"
        if not self._holding:
            self._hold(state)
        return f"{why}: braking to a hold point"

    def _hold(self, state: NDArray) -> None:
        """Give the tracker a one-point path at the chair's position: brake and hold there."""
        point = state[:2].copy()
        self.tracker.set_path(point[None, :])
        self._path, self._waypoints, self._times = point[None, :], point[None, :], None
        self._holding = True

    def _set_tracker_path(
        self, path: NDArray[np.float64], state: NDArray, times: NDArray[np.float64] | None
    ) -> None:
        """Hand ``path`` (with its times, if any) and, for a goal yaw, headings to the tracker."""
        yaw = None
        if len(self.goal) == 3:  # type: ignore[arg-type]
            # Headings along the path, the goal's yaw at the end (the tracker's final heading).
            d = np.diff(path, axis=0)
            yaw = np.concatenate([[state[2]], np.arctan2(d[:, 1], d[:, 0])])
            yaw[-1] = self.goal[2]  # type: ignore[index]
        if times is None:
            self.tracker.set_path(path, yaw)
        else:
            self.tracker.set_path(path, yaw, times)
        self._path, self._waypoints = path, path
        self._holding = False

    # ----------------------------------------------------------- private
    def _clear_plan(self) -> None:
        self._path: NDArray[np.float64] | None = None
        self._times: NDArray[np.float64] | None = None
        self._timed: Any = None
        self._invalid_since: float | None = None
        self._holding = False
        self._final = False
        self._last_valid = False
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
        if t - self._plan_time < cfg.min_replan_interval - 1e-9:
            return None
        # The last metres are the tracker's (module notes, "Replanning policy").
        if self.tracker.done or self._near_goal(state):
            return None
        if cfg.replan_period is not None and t - self._plan_time >= cfg.replan_period - 1e-9:
            return "period"
        if getattr(self.tracker, "stalled", False):  # the tracker cannot follow this path
            return "stalled"
        ahead = self._path_ahead(state[:2])
        if cfg.replan_when_blocked and self._blocked(ahead):
            return "blocked"
        if cfg.replan_people_cost:
            if self._people_cost(ahead, people) - self._plan_cost > cfg.people_cost_change:
                return "people_cost"
        return None

    def _near_goal(self, state: NDArray) -> bool:
        """Whether the chair is within ``final_approach`` of the goal."""
        assert self.goal is not None
        return float(np.hypot(*(state[:2] - self.goal[:2]))) <= self.config.final_approach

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

    def _planning_grid(self, people: Pedestrians | None = None) -> OccupancyGrid:
        """The static map with the remembered unmapped points (and ``people``) marked occupied."""
        pts = self._memory.points
        crowd = people is not None and len(people) > 0
        if len(pts) == 0 and not crowd:
            return self.grid
        data = self.grid.data.copy()
        name = self.grid.name
        if len(pts):
            cells = self.grid.world_to_cell(pts)
            cells = cells[self.grid.cells_in_bounds(cells)]
            data[cells[:, 1], cells[:, 0]] = OCCUPIED
            name += " + scans"
        if crowd:
            assert people is not None
            data[_disc_mask(self.grid, people, self.config.people_inflation)] = OCCUPIED
            name += " + people"
        return self.grid.replace(data=data, name=name)

    def _replan(
        self, state: NDArray, t: float, people: Pedestrians | None, reason: str
    ) -> str | None:
        """Plan from the robot to the goal; None on success, the error text on a kept path."""
        assert self.goal is not None and self.planner is not None
        obstacles = people if self.config.people_as_obstacles else None
        try:
            result = self._plan_on(self._planning_grid(obstacles), state, people)
        except PlanningError as exc:
            if reason == "start" and obstacles is not None and len(obstacles):
                # The first plan must not fail because somebody stands near the goal now.
                try:
                    result = self._plan_on(self._planning_grid(), state, people)
                except PlanningError:
                    raise exc from None
            elif reason == "start":
                raise
            else:
                self._plan_time = t  # do not retry before min_replan_interval
                return f"{type(exc).__name__}: {exc}"
        self._install(result, state, t, people)
        return None

    def _plan_on(
        self, grid: OccupancyGrid, state: NDArray, people: Pedestrians | None
    ) -> PlanResult:
        assert self.goal is not None and self.planner is not None
        problem = Problem(
            grid,
            _snap_start(grid, state[:3], self.config),
            self.goal,
            robot_radius=self.config.robot_radius,
            cost=self._cost_layer(people),
            unknown=self.config.unknown,
            seed=self.config.seed,
            time_limit=self.config.planner_time_limit,
            max_iterations=self.config.planner_max_iterations,
        )
        return self.planner.plan(problem)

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


def _disc_mask(grid: OccupancyGrid, people: Pedestrians, margin: float) -> NDArray[np.bool_]:
    """Cells whose centre lies within each person's radius plus ``margin`` of the person.

    Examples
    --------
    >>> g = OccupancyGrid(np.zeros((10, 10), np.int8), 0.1)
    >>> int(_disc_mask(g, Pedestrians([1], [[0.5, 0.5]], [[0.0, 0.0]], 0.1), 0.0).sum())
    4
    """
    mask = np.zeros(grid.shape, dtype=bool)
    for (px, py), r in zip(people.positions, people.radii, strict=True):
        reach = float(r) + margin
        lo, hi = grid.world_to_cell(np.array([[px - reach, py - reach], [px + reach, py + reach]]))
        ix0, iy0 = max(int(lo[0]), 0), max(int(lo[1]), 0)
        ix1, iy1 = min(int(hi[0]), grid.width - 1), min(int(hi[1]), grid.height - 1)
        if ix1 < ix0 or iy1 < iy0:
            continue  # off the map
        ix, iy = np.meshgrid(np.arange(ix0, ix1 + 1), np.arange(iy0, iy1 + 1))
        centres = grid.cell_to_world(np.column_stack([ix.ravel(), iy.ravel()]))
        inside = np.hypot(centres[:, 0] - px, centres[:, 1] - py) <= reach + 1e-9
        mask[iy.ravel()[inside], ix.ravel()[inside]] = True
    return mask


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
