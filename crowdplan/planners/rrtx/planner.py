"""One-shot RRTX for the planner registry: a static plan in (x, y), or in (x, y, t).

:class:`RRTXPlanner` is registered as ``"rrtx"`` (``make_planner("rrtx", **fields)`` with
:class:`~crowdplan.planners.rrtx.config.RRTXConfig` fields): it grows one tree from the
goal for ``problem.max_iterations`` samples and returns the tree path from the start. In
the plane the edge cost is the length plus ``problem.cost`` per metre; in space-time
(``space="xyt"``) it is the travel time, with no people (the replanner plans among them).

Examples
--------
>>> import numpy as np
>>> from crowdplan.maps.grid import OccupancyGrid
>>> from crowdplan.planners.base import Problem
>>> data = np.zeros((30, 30), np.int8); data[0:20, 15] = 100
>>> problem = Problem(OccupancyGrid(data, 0.1), (0.5, 0.5), (2.5, 0.5), robot_radius=0.1,
...                   max_iterations=600, seed=3)
>>> result = RRTXPlanner(RRTXConfig(delta=0.6)).plan(problem)
>>> result.positions[[0, -1]].tolist(), bool(result.length > 3.0)   # around the wall
([[0.5, 0.5], [2.5, 0.5]], True)
"""

from __future__ import annotations

import time

import numpy as np

from crowdplan.core import NoValidPathFound, PlannerTimedOut
from crowdplan.planners.base import (
    CostBreakdown,
    PlanResult,
    PlanStats,
    Problem,
    register_planner,
)
from crowdplan.planners.rrtx.config import RRTXConfig
from crowdplan.planners.rrtx.replanner import _static_length, _window
from crowdplan.planners.rrtx.spaces import PlaneSpace, SpaceTimeSpace
from crowdplan.planners.rrtx.tree import RRTX

__all__ = ["RRTXPlanner"]


@register_planner(
    "rrtx", RRTXConfig, summary="RRTX: goal-rooted replanning tree (x, y) or (x, y, t)"
)
class RRTXPlanner:
    """One-shot RRTX for the registry: static (x, y), or (x, y, t) with no people.

    ``problem.max_iterations`` samples (default ``config.initial_samples``),
    optionally cut by ``problem.time_limit``; the path is the tree path from
    the start to the goal. ``problem.cost`` (per metre) is part of the edge
    cost in the plane.
    """

    name = "rrtx"

    def __init__(self, config: RRTXConfig | None = None) -> None:
        self.config = config or RRTXConfig()

    def plan(self, problem: Problem) -> PlanResult:
        """Solve ``problem`` or raise :class:`NoValidPathFound` / :class:`PlannerTimedOut`."""
        t_start = time.perf_counter()
        problem.check_endpoints()
        cfg = self.config
        rng = np.random.default_rng(problem.seed)
        start, goal = problem.start[:2], problem.goal[:2]
        samples = problem.max_iterations or cfg.initial_samples
        deadline = None if problem.time_limit is None else t_start + problem.time_limit
        if cfg.space == "xy":
            space: PlaneSpace | SpaceTimeSpace = PlaneSpace(
                problem.grid, problem.robot_radius, problem.unknown, cost_layer=problem.cost
            )
            tree = RRTX(space, goal, cfg.tree_config(), rng)
            pose = start.copy()
        else:
            window = cfg.time_horizon
            if cfg.horizon_slack is not None:  # no static path: RRTX says so below
                length, _ = _static_length(problem.grid, start, goal, problem.robot_radius,
                                           problem.unknown)  # fmt: skip
                window = _window(cfg.replan_config(), length)
            space = SpaceTimeSpace(
                problem.grid,
                problem.robot_radius,
                problem.unknown,
                v_max=cfg.v_max,
                t_now=0.0,
                t_max=window,
                start_xy=start,
                goal_xy=goal,
            )
            tree = RRTX(space, None, cfg.tree_config(), rng)
            for tk in np.arange(cfg.goal_dt, window + 1e-9, cfg.goal_dt):
                tree.insert_goal_node([goal[0], goal[1], float(tk)])
            pose = np.array([start[0], start[1], 0.0])
        tree.set_robot(pose)
        tree.grow(samples, deadline)
        tree.set_robot(pose)
        elapsed = time.perf_counter() - t_start
        if tree.v_bot < 0:
            err = (
                PlannerTimedOut if deadline and time.perf_counter() > deadline else NoValidPathFound
            )
            raise err(
                f"rrtx found no path from ({start[0]:g}, {start[1]:g}) to ({goal[0]:g}, "
                f"{goal[1]:g}) on map {problem.grid.name} with {tree.n_alive - 1} nodes "
                f"after {tree.counters.samples} samples"
            )
        states = np.vstack([pose[None], tree.X[tree.tree_path(tree.v_bot)]])
        parts = space.edge_parts(states[:-1], states[1:])
        stats = PlanStats(
            "rrtx",
            elapsed,
            iterations=tree.counters.samples,
            tree_size=tree.n_alive - 1,
            seed=problem.seed,
            extra={"radius": tree.radius(), "space": cfg.space},
        )
        if cfg.space == "xy":
            cost = CostBreakdown(float(parts["length"].sum()), crowd=float(parts["crowd"].sum()))
            return PlanResult(states, cost, stats)
        duration = float(states[-1, 2] - states[0, 2])
        cost = CostBreakdown(float(parts["length"].sum()), total=duration)
        return PlanResult(states[:, :2], cost, stats, time=states[:, 2])
