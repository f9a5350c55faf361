"""OMPL's optimising sampling planners behind crowdplan's :class:`Problem` / :class:`PlanResult`.

Five planners of OMPL 2.x (``ompl.geometric``), all with the same configuration
(:class:`OMPLPlannerConfig`), validity check and objective:

====================  =====================  ===========================================
name                  OMPL class             what ``problem.max_iterations`` counts
====================  =====================  ===========================================
``rrtstar``           ``RRTstar``            RRT* loop iterations (``numIterations()``)
``informed-rrtstar``  ``InformedRRTstar``    the same
``bitstar``           ``BITstar``            BIT* iterations (``numIterations()``)
``prmstar``           ``PRMstar``            roadmap milestones, checked between solves
``fmt``               ``FMT``                the number of samples (FMT* is one-shot)
====================  =====================  ===========================================

The robot's centre moves in the map's metric frame; a state is valid when its
cell is free in :meth:`Problem.blocked`.  Every returned path is checked with
crowdplan's exact rule (:meth:`DiscChecker.segments_free`) and a failing segment
is repaired by grid A* (``stats.extra["repaired_segments"]``), or the planner
raises :class:`NoValidPathFound`.  Without a cost layer the objective is OMPL's
path length; with one, a Python objective with the cost A* uses,
``|b - a| + integral of the per-metre field`` along ``a -> b``, so the costs of
A* and these planners compare.  Budgets: ``problem.time_limit`` and/or
``problem.max_iterations`` (else ``config.time_limit``); the best cost over time
is in ``stats.extra["cost_over_time"]``.  With an iteration budget RRT*,
InformedRRT*, BIT* and FMT* are reproducible from ``problem.seed``
(``stats.extra["deterministic"]``).  How each part is done, and the measured
speed of the crowd objective: ``docs/design/sampling-planners.md``.

Examples
--------
>>> import numpy as np
>>> from crowdplan.maps.grid import OccupancyGrid
>>> from crowdplan.planners.base import Problem, make_planner
>>> data = np.zeros((20, 20), np.int8); data[0:15, 10] = 100
>>> grid = OccupancyGrid(data, resolution=0.1)
>>> problem = Problem(grid, start=(0.25, 0.25), goal=(1.75, 0.25), max_iterations=300, seed=1)
>>> result = make_planner("rrtstar").plan(problem)
>>> result.positions[[0, -1]].tolist()
[[0.25, 0.25], [1.75, 0.25]]
>>> bool(result.length > 2.5)  # around the wall's top end, not through it
True
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou
from scipy import ndimage

from crowdplan.core import InvalidArgument, NoValidPathFound, PlannerTimedOut
from crowdplan.core.fields import fraction, integer, nonnegative, positive, real, validate
from crowdplan.costmaps.edge_kernels import CrowdEdgeCost
from crowdplan.maps.collision import DiscChecker
from crowdplan.maps.traversal import segment_integrals
from crowdplan.planners.astar import astar_grid, shortcut_path
from crowdplan.planners.base import (
    CostBreakdown,
    PlanResult,
    PlanStats,
    PlanTree,
    Problem,
    register_planner,
)

__all__ = [
    "BITstarPlanner",
    "FMTPlanner",
    "InformedRRTstarPlanner",
    "OMPLPlannerConfig",
    "PRMstarPlanner",
    "RRTstarPlanner",
    "path_cost",
    "repair_path",
]


# ------------------------------------------------------------------ config
@dataclass(frozen=True)
class OMPLPlannerConfig:
    """Options shared by the OMPL planners (each uses those that apply to it).

    Parameters
    ----------
    range : float, optional
        Longest edge the RRT* family adds, metres (OMPL ``setRange``); None
        keeps OMPL's default (a fifth of the space's extent).
    goal_bias : float
        Probability of sampling the goal (RRT* family), in ``[0, 1]``.
    rewire_factor : float
        Multiplier of the rewiring radius or neighbour count (RRT* family,
        BIT*), ``>= 1`` keeps asymptotic optimality.
    k_nearest : bool
        Rewire to the k nearest instead of all within a radius (RRT* family,
        BIT*; FMT* always uses k nearest, its radius version crashed with a
        Python objective). OMPL 2.0.1's k is ``rewire_factor * 2**(d+1) * e *
        (1 + 1/d) * log n`` (about 36 log n in 2-D), which makes RRT* several
        times slower per vertex than the radius version; hence the default.
    simplify : bool
        Post-process the path with OMPL's simplifier, kept only if it does not
        raise the cost.
    goal_tolerance : float
        Radius of the goal region, metres; 0 means the exact goal state.
    check_resolution : float
        Largest step between states checked along a motion, in cells (0, 1].
    samples_per_batch : int
        BIT* batch size.
    num_samples : int
        FMT* sample count when ``problem.max_iterations`` is not set.
    time_limit : float
        Budget in seconds when the problem sets neither ``time_limit`` nor
        ``max_iterations``.
    poll_interval : float
        Length of each ``solve`` call of PRM*, seconds.
    cost_threshold : float, optional
        Stop as soon as the best solution's cost, in the planner's objective (as in
        ``stats.extra["cost_over_time"]``), is at or below this (OMPL's notion of a
        satisfied objective; ``stats.extra["stopped_by"]`` is then ``"cost"``); None
        uses the whole budget.
    record_tree : bool
        Put the planner's graph (OMPL ``PlannerData``: the tree, or PRM*'s
        roadmap) in ``stats.extra["tree"]`` as a
        :class:`~crowdplan.planners.base.PlanTree` in the map frame, for
        ``crowdplan plan --plot-tree``. Off by default: reading it costs a
        Python call per vertex.

    Examples
    --------
    >>> OMPLPlannerConfig(range=2.0).range
    2.0
    >>> OMPLPlannerConfig(goal_bias=2.0)
    Traceback (most recent call last):
    ...
    crowdplan.core.InvalidArgument: OMPLPlannerConfig.goal_bias must be in [0, 1], got 2.0
    """

    range: float | None = positive(None, none=True, unit="metres")
    goal_bias: float = fraction(0.05)
    rewire_factor: float = positive(1.1)
    k_nearest: bool = False
    simplify: bool = False
    goal_tolerance: float = nonnegative(0.0)
    check_resolution: float = real(0.5, gt=0.0, le=1.0, unit="cells")
    samples_per_batch: int = integer(100, ge=1)
    num_samples: int = integer(1000, ge=1)
    time_limit: float = positive(1.0, unit="seconds")
    poll_interval: float = positive(0.05, unit="seconds")
    record_tree: bool = False
    cost_threshold: float | None = real(None, none=True)

    def __post_init__(self) -> None:
        validate(self)


# --------------------------------------------------------------- path cost
def path_cost(problem: Problem, positions: NDArray[np.float64]) -> tuple[float, float]:
    """Length (m) and cost-layer part of a world polyline (N, 2), as A* defines them.

    The cost-layer part is the integral of ``problem.cost`` (per metre) along
    the polyline by exact traversal; 0 without a layer.

    Examples
    --------
    >>> import numpy as np
    >>> from crowdplan.maps.grid import OccupancyGrid
    >>> grid = OccupancyGrid(np.zeros((1, 4), np.int8), resolution=0.5)
    >>> problem = Problem(grid, (0.25, 0.25), (1.75, 0.25), cost=np.full((1, 4), 2.0))
    >>> path_cost(problem, np.array([[0.25, 0.25], [1.75, 0.25]]))
    (1.5, 3.0)
    """
    pts = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    if len(pts) < 2:
        return 0.0, 0.0
    length = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
    if problem.cost is None:
        return length, 0.0
    uv = problem.grid.world_to_grid(pts)
    crowd = float(segment_integrals(problem.cost, uv[:-1], uv[1:]).sum()) * problem.grid.resolution
    return length, crowd


# ------------------------------------------------------------------ repair
def repair_path(
    problem: Problem, positions: NDArray[np.float64], checker: DiscChecker | None = None
) -> tuple[NDArray[np.float64], int]:
    """Make a polyline collision-free under :class:`DiscChecker`; return it and the repair count.

    Each segment that touches a blocked cell is replaced by the grid A* path
    between its end points (same cost field), straightened by
    :func:`shortcut_path`. The end points of every segment must lie in free
    cells (OMPL's states do).

    Raises
    ------
    NoValidPathFound
        If a segment's end points are not connected, or the repaired piece
        still touches a blocked cell (an end point on a blocked cell's edge).

    Examples
    --------
    >>> import numpy as np
    >>> from crowdplan.maps.grid import OccupancyGrid
    >>> data = np.zeros((4, 4), np.int8); data[2, 2] = 100
    >>> problem = Problem(OccupancyGrid(data, resolution=1.0), (0.5, 0.5), (3.5, 3.5))
    >>> fixed, n = repair_path(problem, np.array([[0.5, 0.5], [3.5, 3.5]]))  # through the block
    >>> n, fixed[[0, -1]].tolist()
    (1, [[0.5, 0.5], [3.5, 3.5]])
    """
    pts = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    checker = checker or DiscChecker(problem.grid, problem.robot_radius, problem.unknown)
    if len(pts) < 2:
        return pts, 0
    ok = checker.segments_free(pts[:-1], pts[1:])
    if ok.all():
        return pts, 0
    pieces = [pts[:1]]
    for i in range(len(pts) - 1):
        piece = pts[i : i + 2] if ok[i] else _detour(problem, checker, pts[i], pts[i + 1])
        pieces.append(piece[1:])
    return np.vstack(pieces), int((~ok).sum())


def _detour(
    problem: Problem, checker: DiscChecker, a: NDArray[np.float64], b: NDArray[np.float64]
) -> NDArray[np.float64]:
    """A collision-free polyline from ``a`` to ``b`` through grid A* and line of sight."""
    grid = problem.grid
    ca, cb = grid.world_to_cell(np.vstack([a, b]))
    blocked = checker.blocked
    where = f"segment ({a[0]:g}, {a[1]:g}) -> ({b[0]:g}, {b[1]:g}) on map {grid.name or 'unnamed'}"
    if (
        not grid.cells_in_bounds(np.vstack([ca, cb])).all()
        or blocked[ca[1], ca[0]]
        or blocked[cb[1], cb[0]]
    ):
        raise NoValidPathFound(f"cannot repair {where}: an end point is in a blocked cell")
    found = astar_grid(blocked, (int(ca[0]), int(ca[1])), (int(cb[0]), int(cb[1])), problem.cost)
    if found is None:
        raise NoValidPathFound(f"cannot repair {where}: its end points are not connected")
    centres = grid.cell_to_world(found.cells)
    poly = np.vstack([a, centres[1:-1], b]) if len(centres) > 1 else np.vstack([a, b])
    keep = shortcut_path(grid, poly, problem.robot_radius, problem.unknown, problem.cost)
    piece = poly[keep]
    if not checker.path_free(piece):
        # The shortcut keeps the first and last segments as they are; through
        # the cell centres they stay inside the end points' own cells.
        piece = np.vstack([a, centres, b])
        if not checker.path_free(piece):
            raise NoValidPathFound(
                f"cannot repair {where}: an end point lies on a blocked cell's edge"
            )
    return piece


# ------------------------------------------------------------- OMPL pieces
@contextlib.contextmanager
def _quiet_ompl() -> Iterator[None]:
    """Silence OMPL's console for the duration, restoring the caller's level."""
    previous = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_NONE)
    try:
        yield
    finally:
        ou.setLogLevel(previous)


def _ompl_seed(seed: int) -> int:
    """OMPL's seed generator takes a uint32 > 0 (0 would be replaced)."""
    return int(seed) % 0xFFFFFFFF + 1


class _CrowdObjective(ob.OptimizationObjective):
    """Length plus the integral of a per-metre cost field, in the local metric frame.

    Every overridden method is defined here, in the class that is
    instantiated: the bindings look overrides up in its own ``__dict__``.
    ``combineCosts`` and ``isCostBetterThan`` are not overridden, so they stay
    C++ calls. The edge cost is :class:`~crowdplan.costmaps.edge_kernels.CrowdEdgeCost`'s
    compiled kernel, called directly from ``motionCost`` (one Python frame per
    call, no array made).
    """

    def __init__(self, si: ob.SpaceInformation, per_metre: NDArray[np.float64], res: float):
        super().__init__(si)
        edge = CrowdEdgeCost(per_metre, res)
        self._kernel = edge.kernel
        self._data = edge.data
        self._inv = edge.inv_resolution
        self._res = edge.resolution
        self._identity = ob.Cost(0.0)
        self.setCostThreshold(ob.Cost(0.0))  # never "satisfied": keep optimising
        # Load (or compile) the kernel now, not inside the first timed solve.
        edge(0.0, 0.0, 0.0, 0.0)

    def stateCost(self, s: ob.State) -> ob.Cost:
        return self._identity

    def motionCost(self, s1: ob.State, s2: ob.State) -> ob.Cost:
        # The hot path: four state reads and one compiled call.
        return _Cost(self._kernel(self._data, s1[0], s1[1], s2[0], s2[1], self._inv, self._res))

    def motionCostHeuristic(self, s1: ob.State, s2: ob.State) -> ob.Cost:
        return _Cost(math.hypot(s2[0] - s1[0], s2[1] - s1[1]))


_Cost = ob.Cost  # a module global: one lookup fewer per motionCost call


def _validity_fn(blocked: NDArray[np.bool_], res: float) -> Callable[[ob.State], bool]:
    """A cheap state validity callable over a padded ``bytes`` copy of the mask."""
    h, w = blocked.shape
    padded = np.ones((h + 1, w + 1), np.uint8)
    padded[:h, :w] = blocked
    lookup = padded.tobytes()
    row = w + 1
    inv = 1.0 / res

    def is_valid(state: ob.State) -> bool:
        # Bounds are [0, w * res] x [0, h * res]: int() is floor there, and
        # the padded row/column make the upper bound a blocked cell.
        return not lookup[int(state[1] * inv) * row + int(state[0] * inv)]

    return is_valid


@dataclass
class _Setup:
    """The OMPL objects of one query (dropped together when the query ends)."""

    space: ob.RealVectorStateSpace
    si: ob.SpaceInformation
    pdef: ob.ProblemDefinition
    objective: ob.OptimizationObjective
    planner: Any


# ------------------------------------------------------------------ planner
class _OMPLPlanner:
    """Common adapter: build the OMPL objects, solve within the budget, check and repair."""

    name: ClassVar[str] = ""
    # Whether the planner is single-threaded, so a Python termination condition is safe.
    _python_ptc: ClassVar[bool] = True

    def __init__(self, config: OMPLPlannerConfig | None = None) -> None:
        self.config = config if config is not None else OMPLPlannerConfig()

    # -- to specialise
    def _make(self, si: ob.SpaceInformation, problem: Problem) -> Any:
        raise NotImplementedError

    def _iterations(self, planner: Any) -> int:
        """The count ``problem.max_iterations`` bounds."""
        return int(planner.numIterations())

    def _reported_iterations(self, planner: Any) -> int:
        return self._iterations(planner)

    def _best_cost(self, setup: _Setup) -> float:
        return float(setup.planner.bestCost().value())

    # -- the query
    def plan(self, problem: Problem) -> PlanResult:
        """Solve ``problem``; raise a :class:`crowdplan.core.PlanningError` subclass if not.

        Raises
        ------
        StartOccupied, GoalOccupied, StartOutsideMapBounds, GoalOutsideMapBounds
            From :meth:`Problem.check_endpoints`.
        NoValidPathFound
            Start and goal are in different free regions (checked on the grid
            before sampling), or a path could not be made collision-free.
        PlannerTimedOut
            The budget ran out before an exact solution was found; its
            ``stats`` attribute holds the :class:`PlanStats` of the run.
        """
        t0 = time.perf_counter()
        problem.check_endpoints()
        blocked = problem.blocked()
        _check_connected(problem, blocked)
        with _quiet_ompl():
            ou.RNG.setSeed(_ompl_seed(problem.seed))
            setup = self._build(problem, blocked)
            try:
                history, stopped = self._solve(setup, problem, t0)
                raw = self._solution(setup, problem)
                iterations = self._reported_iterations(setup.planner)
                vertices = _vertex_count(setup)
                tree = _planner_tree(setup, problem) if self.config.record_tree else None
                ompl_cost = _solution_cost(setup)
                if raw is None:
                    error = PlannerTimedOut(self._timeout_message(problem, iterations, vertices))
                    # what was done, for benchmarks that count unsolved runs
                    error.stats = PlanStats(
                        self.name, time.perf_counter() - t0, iterations, 0, vertices, problem.seed
                    )
                    raise error
                positions, repaired = repair_path(problem, raw)
                simplified = False
                if self.config.simplify:
                    positions, simplified, more = self._simplify(setup, problem, positions)
                    repaired += more
            finally:
                # Drop every OMPL object of the query before returning; BIT*
                # keeps its space alive (nanobind reports it leaked at exit)
                # unless cleared first.
                setup.planner.clear()
                del setup
        length, crowd = path_cost(problem, positions)
        return PlanResult(
            positions=positions,
            cost=CostBreakdown(length=length, crowd=crowd, total=length + crowd),
            stats=PlanStats(
                planner=self.name,
                time_s=time.perf_counter() - t0,
                iterations=iterations,
                tree_size=vertices,
                seed=problem.seed,
                extra={
                    "cost_over_time": history,
                    "ompl_cost": ompl_cost,
                    "objective": "length" if _has_no_cost(problem) else "length+cost",
                    "repaired_segments": repaired,
                    "simplified": simplified,
                    "stopped_by": stopped,
                    "deterministic": stopped != "time" and self._python_ptc,
                    **({"tree": tree} if tree is not None else {}),
                },
            ),
        )

    def _build(self, problem: Problem, blocked: NDArray[np.bool_]) -> _Setup:
        grid = problem.grid
        res = grid.resolution
        space = ob.RealVectorStateSpace(2)
        bounds = ob.RealVectorBounds(2)
        for axis, cells in ((0, grid.width), (1, grid.height)):
            bounds.setLow(axis, 0.0)
            bounds.setHigh(axis, cells * res)
        space.setBounds(bounds)
        si = ob.SpaceInformation(space)
        si.setStateValidityChecker(_validity_fn(blocked, res))
        si.setStateValidityCheckingResolution(
            self.config.check_resolution * res / si.getMaximumExtent()
        )
        si.setup()
        if _has_no_cost(problem):
            objective = ob.PathLengthOptimizationObjective(si)
        else:
            objective = _CrowdObjective(si, np.ascontiguousarray(problem.cost), res)
        pdef = ob.ProblemDefinition(si)
        start, goal = (grid.world_to_grid(p[:2])[0] * res for p in (problem.start, problem.goal))
        states = []
        for xy in (start, goal):
            state = si.allocState()
            state[0], state[1] = float(xy[0]), float(xy[1])
            states.append(state)
        tolerance = self.config.goal_tolerance or np.finfo(float).eps
        pdef.setStartAndGoalStates(states[0], states[1], tolerance)  # copies the states
        pdef.setOptimizationObjective(objective)
        planner = self._make(si, problem)
        planner.setProblemDefinition(pdef)
        planner.setup()
        return _Setup(space, si, pdef, objective, planner)

    def _solve(
        self, setup: _Setup, problem: Problem, t0: float
    ) -> tuple[list[tuple[float, float]], str]:
        """Run the planner within the budget; return the cost history and what stopped it."""
        time_limit = problem.time_limit
        if time_limit is None and problem.max_iterations is None:
            time_limit = self.config.time_limit
        deadline = math.inf if time_limit is None else time.perf_counter() + time_limit
        max_it = problem.max_iterations
        history: list[tuple[float, float]] = []
        stopped = ["solved"]
        planner = setup.planner
        start = time.perf_counter()

        def record() -> None:
            cost = self._best_cost(setup)
            if math.isfinite(cost) and (not history or cost != history[-1][1]):
                history.append((time.perf_counter() - start, cost))

        threshold = self.config.cost_threshold

        def stop() -> bool:
            record()
            if threshold is not None and history and history[-1][1] <= threshold:
                stopped[0] = "cost"
                return True
            if max_it is not None and self._iterations(planner) >= max_it:
                stopped[0] = "iterations"
                return True
            if time.perf_counter() >= deadline:
                stopped[0] = "time"
                return True
            return False

        if self._python_ptc:
            planner.solve(ob.PlannerTerminationCondition(stop))  # no period: same thread
            record()
        else:
            while not stop():
                planner.solve(
                    min(self.config.poll_interval, max(deadline - time.perf_counter(), 1e-3))
                )
        return history, stopped[0]

    def _solution(self, setup: _Setup, problem: Problem) -> NDArray[np.float64] | None:
        """The best exact solution as world positions from the exact start to the exact goal."""
        if not setup.pdef.hasExactSolution():
            return None
        local = _path_states(setup.pdef.getSolutionPath())
        return _to_world(problem, local)

    def _simplify(
        self, setup: _Setup, problem: Problem, positions: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], bool, int]:
        """OMPL's simplifier on the repaired path, kept only if not costlier."""
        res = problem.grid.resolution
        local = problem.grid.world_to_grid(positions) * res
        path = og.PathGeometric(setup.si)
        for x, y in local:
            state = setup.si.allocState()
            state[0], state[1] = float(x), float(y)
            path.append(state)
        simplifier = og.PathSimplifier(setup.si, setup.pdef.getGoal(), setup.objective)
        simplifier.simplifyMax(path)
        candidate, repaired = repair_path(problem, _to_world(problem, _path_states(path)))
        if sum(path_cost(problem, candidate)) <= sum(path_cost(problem, positions)):
            return candidate, True, repaired
        return positions, False, 0

    def _timeout_message(self, problem: Problem, iterations: int, vertices: int) -> str:
        budget = []
        if problem.time_limit is not None or problem.max_iterations is None:
            budget.append(f"{problem.time_limit or self.config.time_limit:g} s")
        if problem.max_iterations is not None:
            budget.append(f"{problem.max_iterations} iterations")
        s, g = problem.start, problem.goal
        return (
            f"{self.name} found no path from ({s[0]:g}, {s[1]:g}) to ({g[0]:g}, {g[1]:g}) on map "
            f"{problem.grid.name or 'unnamed'} within its budget of {' / '.join(budget)} "
            f"({iterations} iterations, {vertices} vertices)"
        )


def _has_no_cost(problem: Problem) -> bool:
    return problem.cost is None or not np.any(problem.cost)


def _check_connected(problem: Problem, blocked: NDArray[np.bool_]) -> None:
    """Raise NoValidPathFound if start and goal lie in different 4-connected free regions.

    Under the exact (closed-square) collision rule a path can pass from one
    free cell to another only across a shared edge, so 4-connectivity of free
    cells is exactly reachability; sampling planners cannot prove it.
    """
    labels, _ = ndimage.label(~blocked)
    (sx, sy), (gx, gy) = problem.grid.world_to_cell(
        np.vstack([problem.start[:2], problem.goal[:2]])
    )
    if labels[sy, sx] != labels[gy, gx]:
        raise NoValidPathFound(
            f"no path from start ({problem.start[0]:g}, {problem.start[1]:g}) to goal "
            f"({problem.goal[0]:g}, {problem.goal[1]:g}) on map {problem.grid.name or 'unnamed'} "
            f"for robot radius {problem.robot_radius:g} m: they are in different free regions"
        )


def _path_states(path: og.PathGeometric) -> NDArray[np.float64]:
    """The states of an OMPL path as an (N, 2) array (no bulk accessor exists)."""
    out = np.empty((path.getStateCount(), 2))
    for i in range(len(out)):
        state = path.getState(i)
        out[i] = state[0], state[1]
    return out


def _to_world(problem: Problem, local: NDArray[np.float64]) -> NDArray[np.float64]:
    """Local metric states to world positions, pinned to the exact start and goal."""
    grid = problem.grid
    world = grid.grid_to_world(local / grid.resolution)
    start, goal = problem.start[:2], problem.goal[:2]
    if len(world) < 2:
        return np.vstack([start, goal])
    world[0] = start
    # The last state is the goal itself, or within goal_tolerance of it.
    if np.linalg.norm(world[-1] - goal) <= 1e-9 * max(1.0, float(np.abs(goal).max())):
        world[-1] = goal
    else:
        world = np.vstack([world, goal])
    return world


def _vertex_count(setup: _Setup) -> int:
    data = ob.PlannerData(setup.si)
    setup.planner.getPlannerData(data)
    return int(data.numVertices())


def _planner_tree(setup: _Setup, problem: Problem) -> PlanTree:
    """The planner's graph (``PlannerData``) as a :class:`PlanTree` in the map frame."""
    data = ob.PlannerData(setup.si)
    setup.planner.getPlannerData(data)
    n = int(data.numVertices())
    local = np.empty((n, 2))
    edges: list[tuple[int, int]] = []
    for i in range(n):
        state = data.getVertex(i).getState()
        local[i] = state[0], state[1]
        edges.extend((i, int(j)) for j in data.getEdges(i))
    pairs = np.array(edges, dtype=np.int64).reshape(-1, 2)
    # A roadmap (PRM*) lists each edge in both directions: keep one of each.
    _, first = np.unique(np.sort(pairs, axis=1), axis=0, return_index=True)
    grid = problem.grid
    return PlanTree(grid.grid_to_world(local / grid.resolution), pairs[np.sort(first)])


def _solution_cost(setup: _Setup) -> float:
    if not setup.pdef.hasExactSolution():
        return math.inf
    return float(setup.pdef.getSolutionPath().cost(setup.objective).value())


# ------------------------------------------------------- registered planners
@register_planner(
    "rrtstar", OMPLPlannerConfig, summary="OMPL RRT* with the crowd-cost objective (anytime)"
)
class RRTstarPlanner(_OMPLPlanner):
    """OMPL's RRT* (see the module docstring).

    Examples
    --------
    >>> RRTstarPlanner(OMPLPlannerConfig(range=1.0)).config.range
    1.0
    """

    name = "rrtstar"
    _ompl_class: ClassVar[Any] = og.RRTstar

    def _make(self, si: ob.SpaceInformation, problem: Problem) -> Any:
        planner = self._ompl_class(si)
        cfg = self.config
        if cfg.range is not None:
            planner.setRange(cfg.range)
        planner.setGoalBias(cfg.goal_bias)
        planner.setRewireFactor(cfg.rewire_factor)
        planner.setKNearest(cfg.k_nearest)
        return planner


@register_planner(
    "informed-rrtstar",
    OMPLPlannerConfig,
    summary="OMPL Informed RRT*: RRT* sampling where a better path can be (anytime)",
)
class InformedRRTstarPlanner(RRTstarPlanner):
    """OMPL's InformedRRT*; with a cost layer its informed sampler rejects by the length bound."""

    name = "informed-rrtstar"
    _ompl_class = og.InformedRRTstar


@register_planner("bitstar", OMPLPlannerConfig, summary="OMPL BIT*: batch informed trees (anytime)")
class BITstarPlanner(_OMPLPlanner):
    """OMPL's BIT* with ``samples_per_batch`` samples per batch."""

    name = "bitstar"

    def _make(self, si: ob.SpaceInformation, problem: Problem) -> Any:
        planner = og.BITstar(si)
        planner.setRewireFactor(self.config.rewire_factor)
        planner.setSamplesPerBatch(self.config.samples_per_batch)
        planner.setUseKNearest(self.config.k_nearest)
        return planner


@register_planner(
    "prmstar", OMPLPlannerConfig, summary="OMPL PRM*: asymptotically optimal roadmap (anytime)"
)
class PRMstarPlanner(_OMPLPlanner):
    """OMPL's PRM*, solved in ``poll_interval`` slices, with the length objective only.

    PRM* looks for solutions in a helper C++ thread that evaluates the
    termination condition and the objective; when either is Python code it
    waits forever for the GIL the solving thread holds (measured: a
    ``solve(0.05)`` with the crowd objective never returned). So PRM* runs
    repeated ``solve(seconds)`` calls with OMPL's C++ timer, and a problem
    with a cost layer raises :class:`InvalidArgument`.
    """

    name = "prmstar"
    _python_ptc = False

    def plan(self, problem: Problem) -> PlanResult:
        """Solve ``problem`` (length objective only; see the class docstring)."""
        if not _has_no_cost(problem):
            raise InvalidArgument(
                "prmstar cannot plan with a cost layer: OMPL's PRM* evaluates the objective in a "
                "helper thread, which deadlocks on a Python objective in the ompl 2.0.1 bindings; "
                "use rrtstar, informed-rrtstar, bitstar or fmt"
            )
        return super().plan(problem)

    def _make(self, si: ob.SpaceInformation, problem: Problem) -> Any:
        return og.PRMstar(si)

    def _iterations(self, planner: Any) -> int:
        return int(planner.milestoneCount())

    def _best_cost(self, setup: _Setup) -> float:
        return _solution_cost(setup)


@register_planner(
    "fmt", OMPLPlannerConfig, summary="OMPL FMT*: fast marching tree on a fixed sample set"
)
class FMTPlanner(_OMPLPlanner):
    """OMPL's FMT*: one pass over ``max_iterations`` (or ``num_samples``) samples."""

    name = "fmt"

    def _make(self, si: ob.SpaceInformation, problem: Problem) -> Any:
        planner = og.FMT(si)
        planner.setNumSamples(problem.max_iterations or self.config.num_samples)
        # OMPL's default k-nearest, whatever k_nearest says: FMT* with a radius
        # and a Python objective crashed (SIGSEGV) in ompl 2.0.1.
        planner.setNearestK(True)
        planner.setExtendedFMT(False)  # else it adds samples past the budget until timed out
        return planner

    def _iterations(self, planner: Any) -> int:
        # FMT* has no iteration counter: its budget is its sample count, set up front.
        return 0

    def _reported_iterations(self, planner: Any) -> int:
        return int(planner.getNumSamples())

    def _best_cost(self, setup: _Setup) -> float:
        return _solution_cost(setup)
