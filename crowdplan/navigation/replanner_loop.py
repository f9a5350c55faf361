"""The replanner loop: call a replanner at a fixed rate and track its timed path.

:class:`ReplannerNavigator` drives a replanner (``update(robot_state, people,
t)``, e.g. :class:`crowdplan.planners.rrtx.RRTXReplanner`): there is no
``plan`` and no replan trigger. It calls ``update`` with the pose, the tracked
people and the time on the first step after
:meth:`~crowdplan.navigation.Navigator.set_goal` (reason ``"start"``) and then
every ``1 / rate`` seconds (reason ``"rate"``; :attr:`ReplannerNavigator.rate`).
The returned timed path (``positions`` (N, 2), ``times`` (N,), ``valid``) goes
to the tracker with its times, so the tracker follows it in time (the
replanner may wait for people to pass).

An invalid path (no path within the replanner's horizon, or a pose it cannot
reconnect) keeps the previous path for ``invalid_hold`` seconds; after that,
or with no previous path, the chair brakes to a hold point where it was and
holds until an update is valid again. Each invalid update is reported in
``replan_error``; a first update being invalid does not raise. Within
``final_approach`` of the goal the replanner is no longer called and the
tracker gets the untimed straight leg to the goal, so that its own arrival
test and final heading finish the run. The replanner sees the static map (not
the remembered scan points) and the people as they are, also outside the map;
the tracker still gets the scans' obstacles. Why:
``docs/design/navigation.md``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from crowdplan.core import InvalidArgument
from crowdplan.humans.state import Pedestrians
from crowdplan.navigation.navigator import Navigator
from crowdplan.navigation.replanners import ReplannerFactory, replanner_factory, replanner_names
from crowdplan.planners.base import corner_waypoints

__all__ = ["ReplannerNavigator"]

_DEFAULT_RATE = 5.0  # Hz, a replanner's update rate when nothing else says


class ReplannerNavigator(Navigator, loop="replanner"):
    """The :class:`~crowdplan.navigation.Navigator` of a replanner (module notes).

    Made by ``Navigator(grid, tracker, planner, ...)`` for a registered
    replanner's name (made for each goal by its factory with
    ``planner_options``) or a replanner object (for its own fixed goal); the
    same parameters.

    Examples
    --------
    >>> from crowdplan.maps.grid import OccupancyGrid
    >>> from crowdplan.tracking import PurePursuit
    >>> grid = OccupancyGrid(np.zeros((60, 100), np.int8), 0.1)
    >>> nav = Navigator(grid, PurePursuit(), "rrtx")
    >>> type(nav).__name__, nav.is_replanner, nav.rate
    ('ReplannerNavigator', True, 5.0)
    """

    _replanner_factory: ReplannerFactory | None = None

    def _attach(self, planner: Any, options: dict[str, Any]) -> None:
        self._replanner_options = options
        if isinstance(planner, str):
            factory = replanner_factory(planner)
            if factory is None:
                raise InvalidArgument(
                    f"no replanner named {planner!r}; replanners: {', '.join(replanner_names())}"
                )
            self._replanner_factory = factory
            if "seed" in options:
                raise InvalidArgument(
                    f"planner_options of {planner!r} may not set 'seed': NavigatorConfig.seed "
                    "seeds the replanner of every goal"
                )
        elif options:
            raise InvalidArgument("planner_options are only for a planner given by name")
        elif not callable(getattr(planner, "update", None)):
            raise InvalidArgument(f"replanner {planner!r} has no update()")
        else:
            self.replanner = planner

    def _accept_goal(self, goal: NDArray[np.float64]) -> None:
        if self._replanner_factory is None and self.replanner is not None:
            own = getattr(self.replanner, "goal", None)
            if own is not None and not np.allclose(np.asarray(own)[:2], goal[:2]):
                raise InvalidArgument(
                    f"goal {goal[:2].tolist()} differs from the given replanner's own goal "
                    f"{np.asarray(own)[:2].tolist()}: register a factory to change goals"
                )

    def _reset(self) -> None:
        super()._reset()
        self._times: NDArray[np.float64] | None = None
        self._timed: Any = None
        self._invalid_since: float | None = None
        self._holding = False
        self._final = False
        self._last_valid = False
        self._plan_time = -np.inf
        if self._replanner_factory is not None:
            self.replanner = None  # made for this goal at the first step

    def _output_fields(self) -> dict[str, Any]:
        return {"plan": None, "times": self._times, "timed_path": self._timed}

    @property
    def done(self) -> bool:
        """Whether the tracker has reached the goal (not while holding after invalid paths)."""
        return self._path is not None and not self._holding and bool(self.tracker.done)

    @property
    def rate(self) -> float:
        """Rate of the replanner's ``update`` calls, Hz.

        ``NavigatorConfig.replan_rate`` if set, else the replanner's own
        ``replan_rate`` or its config's (``cfg.replan_rate``), else a
        ``replan_rate`` in the factory's options, else 5 Hz.
        """
        if self.config.replan_rate is not None:
            return float(self.config.replan_rate)
        for owner in (self.replanner, getattr(self.replanner, "cfg", None)):
            rate = getattr(owner, "replan_rate", None)
            if isinstance(rate, int | float) and rate > 0:
                return float(rate)
        if self._replanner_factory is not None and "replan_rate" in self._replanner_options:
            return float(self._replanner_options["replan_rate"])
        return _DEFAULT_RATE

    def _plan_step(
        self, state: NDArray, t: float, points: NDArray, people: Pedestrians | None
    ) -> tuple[str | None, str | None, bool]:
        reason = self._update_reason(state, t)
        error = self._update(state, t, people) if reason is not None else None
        return reason, error, reason is not None and self._last_valid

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
                self.geometry.planning_radius,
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
        """Hand ``path`` to the tracker and make it the current path and waypoints."""
        self._give_tracker(path, state, times)
        self._path, self._waypoints = path, path
        self._holding = False
