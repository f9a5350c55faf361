"""The planner loop: plan a path, track its waypoints, replan when a trigger fires.

:class:`PlannerNavigator` drives a planner (``plan(problem)``, e.g. A*): it
plans on the static map plus the unmapped obstacles it remembers (and, with
``people_as_obstacles``, the people's discs), with the people's proxemic cost
and the crowd density as the planner's cost layer when their weights are set,
and hands the tracker corner-keeping waypoints
(:func:`~crowdplan.planners.corner_waypoints`). It replans
(:attr:`NavigatorOutput.replan_reason <crowdplan.navigation.NavigatorOutput>`) on

``"start"``
    the first step after :meth:`~crowdplan.navigation.Navigator.set_goal` (always);
``"period"``
    every ``replan_period`` seconds, if set;
``"stalled"``
    the tracker reports ``stalled`` (:attr:`crowdplan.tracking.WheelchairMPC.stalled`);
``"blocked"``
    the next ``blocked_lookahead`` metres of the path pass within the
    planning radius (less one cell) of a remembered unmapped point;
``"people_cost"``
    the people's cost along the rest of the path (mean proxemic cost at points
    0.25 m apart times ``proxemic_weight``, plus the expected people met per metre
    times ``crowd_weight``) has grown by more than ``people_cost_change`` since the
    path was planned.

Apart from ``"start"``, replans are at least ``min_replan_interval`` apart and
none is made within ``final_approach`` of the goal or once the tracker is
``done``: the tracker finishes on the current path. A failed replan keeps the
current path (the error is in ``replan_error``); a failing first plan raises,
unless it failed only because of people as obstacles (then it is planned
without them). A start inside the inflated obstacles is moved to the nearest
free cell within ``start_snap``. Why: ``docs/design/navigation.md``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from crowdplan.core import InvalidArgument, PlanningError
from crowdplan.costmaps.compose import CostLayer, PlanningCost, people_per_metre
from crowdplan.costmaps.crowd_layer import contact_band, crowd_layer
from crowdplan.costmaps.proxemics import proxemic_cost, proxemic_layer
from crowdplan.humans.state import Pedestrians
from crowdplan.maps.grid import OCCUPIED, OccupancyGrid
from crowdplan.navigation.config import NavigatorConfig
from crowdplan.navigation.navigator import Navigator
from crowdplan.navigation.perception import ObstacleMemory
from crowdplan.planners.base import (
    PlanResult,
    Problem,
    corner_waypoints,
    make_planner,
    resample_path,
)

__all__ = ["PlannerNavigator"]

_COST_SAMPLE = 0.25  # m between the path points where the people's cost is evaluated


class PlannerNavigator(Navigator, loop="planner"):
    """The :class:`~crowdplan.navigation.Navigator` of a planner (module notes).

    Made by ``Navigator(grid, tracker, planner, ...)`` for a planner or a
    planner's name; the same parameters. Given directly, a name means the
    registered planner even when a replanner has it too (``"rrtx"``: the
    one-shot RRTX planner).

    Examples
    --------
    >>> from crowdplan.maps.grid import OccupancyGrid
    >>> from crowdplan.tracking import PurePursuit
    >>> grid = OccupancyGrid(np.zeros((60, 100), np.int8), 0.1)  # an empty 10 m x 6 m room
    >>> nav = Navigator(grid, PurePursuit(), "astar")
    >>> type(nav).__name__, nav.is_replanner
    ('PlannerNavigator', False)
    """

    def _attach(self, planner: Any, options: dict[str, Any]) -> None:
        if isinstance(planner, str):
            self.planner = make_planner(planner, **options)
        elif options:
            raise InvalidArgument("planner_options are only for a planner given by name")
        elif not callable(getattr(planner, "plan", None)):
            raise InvalidArgument(f"planner {planner!r} has neither plan() nor update()")
        else:
            self.planner = planner
        cfg = self.config
        self._memory = ObstacleMemory(
            self.grid, cfg.unknown, cfg.known_tolerance, cfg.people_margin
        )

    def _reset(self) -> None:
        super()._reset()
        self._plan: PlanResult | None = None
        self._plan_time = -np.inf
        self._plan_cost = 0.0
        self._progress = 0.0
        self._memory.clear()

    def _output_fields(self) -> dict[str, Any]:
        return {"plan": self._plan}

    def _plan_step(
        self, state: NDArray, t: float, points: NDArray, people: Pedestrians | None
    ) -> tuple[str | None, str | None, bool]:
        self._memory.add(points, people, t, self.config.obstacle_memory)
        reason = self._replan_reason(state, t, people)
        error = None
        if reason is not None:
            error = self._replan(state, t, people, reason)
        return reason, error, reason is not None and error is None

    # ------------------------------------------------------- triggers
    def _replan_reason(self, state: NDArray, t: float, people: Pedestrians | None) -> str | None:
        cfg = self.config
        if self._path is None:
            return "start"
        if t - self._plan_time < cfg.min_replan_interval - 1e-9:
            return None
        # The last metres are the tracker's (docs/design/navigation.md, "Final approach").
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
        return bool((d < self.geometry.planning_radius - self.grid.resolution).any())

    def _people_cost(self, ahead: NDArray, people: Pedestrians | None) -> float:
        """Mean people's cost per metre along the path ahead (proxemic and density)."""
        if len(ahead) < 2:
            return 0.0
        samples = resample_path(ahead, _COST_SAMPLE, include_start=True)
        cost = np.zeros(len(samples))
        if self.config.proxemic_weight > 0 and people is not None and len(people):
            cost += self.config.proxemic_weight * proxemic_cost(
                samples, people.positions, people.velocities
            )
        if self.config.crowd_weight > 0 and self.density is not None:
            # The crowd layer's values (crowd_layer) at the sampled cells only: this runs
            # every step.
            cells = self.grid.world_to_cell(samples)
            ok = self.grid.cells_in_bounds(cells)
            p = self.density.probabilities()[cells[ok, 1], cells[ok, 0]]
            band = contact_band(self.geometry.planning_radius)
            met = people_per_metre(p, self.grid.resolution**2, band)
            cost[ok] += self.config.crowd_weight * met
        return float(cost.mean())

    # ------------------------------------------------------- planning
    def _cost_layer(self, people: Pedestrians | None) -> NDArray[np.float64] | None:
        """The planner's per-metre cost field: the weighted proxemic and crowd-density layers."""
        cfg = self.config
        layers = []
        if cfg.proxemic_weight > 0 and people is not None and len(people):
            prox = proxemic_layer(self.grid, people.positions, people.velocities)
            layers.append(CostLayer("people", prox, cfg.proxemic_weight, "proxemic", "per_metre"))
        if cfg.crowd_weight > 0 and self.density is not None:
            probabilities = self.density.probabilities()
            radius = self.geometry.planning_radius
            layers.append(crowd_layer(probabilities, self.grid, radius, cfg.crowd_weight))
        if not layers:
            return None
        layer = PlanningCost(self.grid, layers).per_metre()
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
            _snap_start(grid, state[:3], self.config, self.geometry.planning_radius),
            self.goal,
            robot_radius=self.geometry.planning_radius,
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
        self._give_tracker(waypoints, state, None)
        self._path, self._waypoints, self._plan = path, waypoints, result
        self._plan_time = t
        self._progress = 0.0
        self._n_plans += 1
        self._plan_cost = self._people_cost(self._path_ahead(state[:2]), people)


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


def _snap_start(
    grid: OccupancyGrid, pose: NDArray, cfg: NavigatorConfig, radius: float
) -> NDArray[np.float64]:
    """``pose`` if free for a disc of ``radius``, else the nearest free cell centre in reach."""
    if grid.is_free(pose[:2], radius, cfg.unknown)[0] or cfg.start_snap == 0:
        return pose
    blocked = grid.inflated_mask(radius, cfg.unknown)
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
