"""The common loop: what both navigators do every control cycle.

:class:`Navigator` is the public entry and the base of the two loops.
``Navigator(grid, tracker, planner, config)`` returns a
:class:`~crowdplan.navigation.planner_loop.PlannerNavigator` for a planner
(``plan(problem)``, or a name of :func:`crowdplan.planners.make_planner`) and a
:class:`~crowdplan.navigation.replanner_loop.ReplannerNavigator` for a
replanner (``update(robot_state, people, t)``, or a name of
:func:`~crowdplan.navigation.replanner_names`, which wins when a name is both).
Both are :class:`Navigator` instances with the same face.

What they share lives here: the goal, the checks of each :meth:`Navigator.step`'s
input, the scans turned into obstacles for the tracker, the people handed to a
tracker that avoids them, the path handed to the tracker (headings towards a
goal yaw), the tracker call and the :class:`NavigatorOutput`. Each loop adds
when and how it plans (``_plan_step``) and resets only its own state
(``_reset``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crowdplan.core import InvalidArgument
from crowdplan.costmaps.density import CameraLayout, CrowdDensityMap
from crowdplan.humans.state import Pedestrians
from crowdplan.maps.grid import OccupancyGrid
from crowdplan.navigation.config import Loop, NavigatorConfig
from crowdplan.navigation.perception import perceive
from crowdplan.navigation.replanners import Replanner, replanner_factory
from crowdplan.planners.base import Planner, PlanResult
from crowdplan.robots.geometry import RobotGeometry
from crowdplan.tracking.base import Command, Tracker

__all__ = ["Navigator", "NavigatorOutput"]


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
        ``"start"``, ``"period"``, ``"stalled"``, ``"blocked"`` or
        ``"people_cost"``; with a replanner ``"start"`` or ``"rate"``.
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


def _loop_of(planner: Any, planner_options: Mapping[str, Any] | None) -> Loop:
    """Which loop drives ``planner``; a bad planner is the planner loop's to refuse."""
    if isinstance(planner, str):
        return "replanner" if replanner_factory(planner) is not None else "planner"
    if not planner_options and callable(getattr(planner, "update", None)):
        return "replanner"
    return "planner"


class Navigator:
    """A planner and a tracker behind one call per control cycle (:mod:`crowdplan.navigation`).

    ``Navigator(...)`` makes the loop that fits ``planner``: a
    :class:`~crowdplan.navigation.planner_loop.PlannerNavigator` or a
    :class:`~crowdplan.navigation.replanner_loop.ReplannerNavigator`.

    Parameters
    ----------
    grid : OccupancyGrid
        The static map the planner plans on.
    tracker : Tracker
        The path follower (e.g. :class:`crowdplan.tracking.WheelchairMPC`);
        its ``prepare()``, if it has one, is called here.
    planner : str, Planner or Replanner
        A registered replanner name (:func:`~crowdplan.navigation.replanner_names`,
        made for each goal with ``planner_options``), a registered planner name
        (built with ``planner_options``), a planner (``plan(problem)``) or a
        replanner (``update(robot_state, people, t)``, for its own fixed goal).
    config : NavigatorConfig, optional
        Waypoint spacing and replanning policy; a field the chosen loop cannot
        read must keep its default
        (:meth:`~crowdplan.navigation.NavigatorConfig.check_loop`).
    geometry : RobotGeometry, optional
        The robot's radii (default :class:`~crowdplan.robots.RobotGeometry`):
        the planner inflates the map by ``planning_radius``, and a tracker
        with ``set_geometry`` (the MPC trackers) is given it here, so the
        planner and the tracker work with one body.
    planner_options : mapping, optional
        Options for :func:`crowdplan.planners.make_planner` or the replanner's
        factory when ``planner`` is a name.
    cameras : CameraLayout, optional
        Ceiling cameras whose counts :meth:`step` accepts (``camera_counts``).
    density_window : int
        Frames the crowd-density map averages.

    Raises
    ------
    InvalidArgument
        Not a grid, a tracker without ``set_path``, ``step`` or ``reset``, a
        planner with neither ``plan`` nor ``update``, options for a planner
        object, a config field the loop cannot read, or a tracker whose own
        radii contradict ``geometry``.
    """

    #: Which loop this class is (set by each loop's class statement).
    loop: ClassVar[Loop]
    _loops: ClassVar[dict[str, type[Navigator]]] = {}
    planner: Planner | None = None
    replanner: Replanner | None = None

    def __init_subclass__(cls, *, loop: Loop | None = None, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if loop is not None:
            cls.loop = loop
            Navigator._loops[loop] = cls

    def __new__(
        cls,
        grid: Any = None,
        tracker: Any = None,
        planner: Any = "astar",
        config: Any = None,
        *,
        planner_options: Mapping[str, Any] | None = None,
        **kwargs: Any,
    ) -> Navigator:  # the remaining keywords are __init__'s
        if cls is Navigator:
            cls = Navigator._loops[_loop_of(planner, planner_options)]
        return super().__new__(cls)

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
        geometry: RobotGeometry | None = None,
    ) -> None:
        if not isinstance(grid, OccupancyGrid):
            raise InvalidArgument(f"grid must be an OccupancyGrid, got {type(grid).__name__}")
        for method in ("set_path", "step", "reset"):
            if not callable(getattr(tracker, method, None)):
                raise InvalidArgument(f"tracker {tracker!r} has no {method}() method")
        config = config or NavigatorConfig()
        config.check_loop(self.loop, planner if isinstance(planner, str) else "")
        geometry = RobotGeometry() if geometry is None else geometry
        if not isinstance(geometry, RobotGeometry):
            raise InvalidArgument(
                f"geometry must be a RobotGeometry, got {type(geometry).__name__}"
            )
        self.grid = grid
        self.geometry = geometry
        self.tracker = tracker
        set_geometry = getattr(tracker, "set_geometry", None)
        if callable(set_geometry):
            set_geometry(geometry)
        prepare = getattr(tracker, "prepare", None)
        if callable(prepare):
            prepare()  # solver set-ups now, not in the first control cycles
        self.config = config
        self._attach(planner, dict(planner_options or {}))
        self.density = CrowdDensityMap(cameras, density_window) if cameras is not None else None
        self.goal: NDArray[np.float64] | None = None
        self._reset()

    # ------------------------------------------------------------ public
    def set_goal(self, goal: ArrayLike) -> None:
        """Set a new goal ``(x, y)`` or ``(x, y, yaw)``; the next :meth:`step` plans."""
        g = np.asarray(goal, dtype=np.float64).reshape(-1)
        if g.shape[0] not in (2, 3) or not np.all(np.isfinite(g)):
            raise InvalidArgument(
                f"goal must be (x, y) or (x, y, yaw) finite numbers, got {goal!r}"
            )
        self._accept_goal(g)
        self.goal = g
        self.tracker.reset()
        self._reset()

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
    def is_replanner(self) -> bool:
        """Whether the navigator drives a replanner (``update`` at a rate) instead of a planner."""
        return self.loop == "replanner"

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
        points, obstacles = perceive(scans, self.config.obstacle_model)
        reason, error, replanned = self._plan_step(state, t, points, people)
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
            **self._output_fields(),
        )

    # ------------------------------------------------- for the two loops
    def _attach(self, planner: Any, options: dict[str, Any]) -> None:
        """Take the planner or replanner (and its options); refuse what the loop cannot drive."""
        raise NotImplementedError

    def _accept_goal(self, goal: NDArray[np.float64]) -> None:
        """Refuse a goal the loop cannot plan to (called by :meth:`set_goal`)."""

    def _plan_step(
        self, state: NDArray, t: float, points: NDArray, people: Pedestrians | None
    ) -> tuple[str | None, str | None, bool]:
        """Plan if due: ``(reason, error, replanned)`` (the :class:`NavigatorOutput` fields)."""
        raise NotImplementedError

    def _output_fields(self) -> dict[str, Any]:
        """The loop's own :class:`NavigatorOutput` fields (``plan``, ``times``, ``timed_path``)."""
        raise NotImplementedError

    def _reset(self) -> None:
        """Forget the plan (a new goal); each loop adds its own state."""
        self._path: NDArray[np.float64] | None = None
        self._waypoints: NDArray[np.float64] | None = None
        self._n_plans = 0

    # ------------------------------------------------------------ shared
    def _near_goal(self, state: NDArray) -> bool:
        """Whether the chair is within ``final_approach`` of the goal."""
        assert self.goal is not None
        return float(np.hypot(*(state[:2] - self.goal[:2]))) <= self.config.final_approach

    def _give_tracker(
        self, path: NDArray[np.float64], state: NDArray, times: NDArray[np.float64] | None
    ) -> None:
        """Hand ``path`` (with its times, if any) and, for a goal yaw, headings to the tracker."""
        assert self.goal is not None
        yaw = None
        if len(self.goal) == 3:
            # Headings along the path, the goal's yaw at the end (the tracker's final heading).
            d = np.diff(path, axis=0)
            yaw = np.concatenate([[state[2]], np.arctan2(d[:, 1], d[:, 0])])
            yaw[-1] = self.goal[2]
        if times is None:
            self.tracker.set_path(path, yaw)
        else:
            self.tracker.set_path(path, yaw, times)

    def _hand_people_to_tracker(self, people: Pedestrians | None) -> None:
        """A tracker with ``set_people`` (the wheelchair MPC's fallback QP) gets the
        people's discs grown by ``people_margin`` (the points the obstacle memory takes
        for people's, not unmapped obstacles) and their speeds."""
        set_people = getattr(self.tracker, "set_people", None)
        if set_people is None:
            return
        if people is None or not len(people):
            set_people(None)
            return
        grown = people.radii + self.config.people_margin
        set_people(
            np.column_stack((people.positions, grown)),
            speeds=people.speeds,
            velocities=people.velocities,
        )
