"""RRT*-MP: RRT* whose steering is a library of optimal motion primitives.

After Sakcak, Bascetta, Ferretti and Prandini, "Sampling-based optimal
kinodynamic planning with motion primitives" (Autonomous Robots 43, 2019),
on the wheelchair library of :mod:`crowdplan.planners.primitives` and the graph
of :mod:`crowdplan.planners.lattice_astar` (same nodes, edges, collision test,
edge cost and endpoint snapping, so lattice A* is its optimality oracle).

The tree lives in dense arrays over all lattice states; a sample already in the
tree is a choose-parent and rewire on the existing node.  Each iteration:

1. **sample** a lattice state: the goal (``goal_bias``), the end of a random
   primitive out of a tree node (``expand_bias``; ``frontier_bias``,
   ``path_bias`` and ``expand_tournament`` choose the node), or a uniform free
   point, steered with probability ``steer_bias`` (the tree's nearest lattice
   point extends by the primitive whose end is nearest to it); once a solution
   exists, samples that cannot improve it are rejected (``informed``);
2. **near and nearest** are the library's reachability: the primitives that end
   in the sample's shape (backward template) and those that start in it;
3. **choose parent** by ``cost(x) + c(x -> z)`` over free edges, then **rewire**
   the forward template's nodes that ``z`` makes cheaper.

Edge cost ``c = J + cost_field_weight * crowd`` (the primitive's time-plus-effort
cost plus the crowd integral along its centreline).  The library is finite, so
on a fixed lattice the tree converges to the lattice-optimal path.  The loop is
a numba kernel (:func:`~crowdplan.planners.lattice_kernel.rrt_run`), run in
chunks between looks at the clock.  Budgets: ``problem.max_iterations`` and
``problem.time_limit``; anytime, it uses the whole budget
(:class:`PlannerTimedOut` without a path).  Randomness: numba's generator, one
per thread, seeded from ``problem.seed``.  Results as lattice A*'s, plus
``stats.extra["history"]`` (``(seconds, iteration, best cost)`` at every
improvement) and ``stats.extra["cost_over_time"]``.  The algorithm step by step
and the measured convergence: ``docs/design/sampling-planners.md``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crowdplan.core import InvalidArgument, PlannerTimedOut
from crowdplan.core.fields import fraction, integer, nonnegative, validate
from crowdplan.planners import lattice_kernel as K
from crowdplan.planners.base import PlanResult, PlanTree, Problem, register_planner
from crowdplan.planners.lattice_astar import LatticeGraph, lattice_path_result, primitive_tree
from crowdplan.planners.primitives import get_library

__all__ = ["RRTStarMP", "RRTStarMPConfig"]

# A rewire must improve a cost by more than this (relative) to count: rounding
# in summed costs must not make nodes trade parents forever.
_IMPROVE_RTOL = 1e-12

# Iterations per kernel call: the wall clock is read between calls.
_CHUNK = 256
# Side, in lattice points, of the square buckets of the nearest-point search.
_BUCKET = 8


@dataclass(frozen=True)
class RRTStarMPConfig:
    """Options of :class:`RRTStarMP`.

    Parameters
    ----------
    library : str, optional
        Path of a primitive library ``.npz``; the shipped default if None.
    cost_field_weight : float
        Seconds of the primitive cost ``J`` worth one unit of ``Problem.cost``'s
        integral (a metre of path for a crowd layer: ``1 / v_max`` prices it as a
        metre of detour at cruise speed), s/m; the field itself is already weighted.
    goal_bias : float
        Probability of sampling the goal.
    expand_bias : float
        Probability of an expansion sample (see the module docstring).
    expand_tournament : int
        An expansion sample extends the best, by cost-to-come plus
        ``distance / v_max`` to the goal, of this many random tree nodes
        (1: a uniformly random node).
    frontier_bias : float
        Share of expansion samples whose tree node is drawn from the tree's
        leaves (nodes without children: the frontier) rather than from all
        nodes, in ``[0, 1]``.
    path_bias : float
        Once a solution exists, share of expansion samples whose node is
        drawn from the current best path (a primitive branching off it, so
        the states next to the path get tried for rewiring), in ``[0, 1]``.
    steer_bias : float
        Share of the uniform samples that are steered, in ``[0, 1]``: the
        tree's lattice point nearest (Euclidean) to a uniform free point
        extends by the primitive whose end is nearest to it, and that end
        is the sample (RRT's extend, with primitives; see the module docstring).
    informed : bool
        Reject samples that cannot improve the current solution.
    max_iterations : int
        Iterations when the problem sets neither ``max_iterations`` nor
        ``time_limit``.
    heading_tolerance : float
        Largest distance, radians, of a goal yaw from a lattice heading.
    substeps : int
        Samples per control interval in the returned trajectory.
    record_tree : bool
        Put the final tree in ``stats.extra["tree"]``: a
        :class:`~crowdplan.planners.base.PlanTree` whose vertices are the
        tree's lattice states and whose edge curves are the primitives'
        knot positions, in the map frame (for ``crowdplan plan --plot-tree``).
    """

    library: str | None = None
    cost_field_weight: float = nonnegative(1.0)
    goal_bias: float = fraction(0.05)
    expand_bias: float = fraction(0.5)
    frontier_bias: float = fraction(0.0)
    path_bias: float = fraction(0.3)
    steer_bias: float = fraction(0.5)
    informed: bool = True
    expand_tournament: int = integer(1, ge=1)
    max_iterations: int = integer(20000, ge=1)
    heading_tolerance: float = nonnegative(1e-3, finite=False)
    substeps: int = integer(4, ge=1)
    record_tree: bool = False

    def __post_init__(self) -> None:
        validate(self)
        if self.goal_bias + self.expand_bias > 1:
            raise InvalidArgument(
                f"RRTStarMPConfig.goal_bias + expand_bias must be <= 1, got "
                f"{self.goal_bias} + {self.expand_bias}"
            )


class _Tree:
    """Cost-to-come, parent and children (linked lists) of every lattice state in the tree.

    The arrays are the ``tree`` argument of
    :func:`~crowdplan.planners.lattice_kernel.rrt_run`, which grows the tree in place.
    """

    def __init__(self, graph: LatticeGraph, roots: NDArray[np.int64]) -> None:
        n = graph.n_states
        self.cost = np.full(n, np.inf)
        self.parent = np.full(n, -1, dtype=np.int64)
        self.via = np.full(n, -1, dtype=np.int64)
        self.first = np.full(n, -1, dtype=np.int64)  # first child
        self.next = np.full(n, -1, dtype=np.int64)  # next sibling
        self.prev = np.full(n, -1, dtype=np.int64)  # previous sibling
        self._nodes = np.empty(n, dtype=np.int64)
        self._nodes[: len(roots)] = roots
        self._size = np.array([len(roots)], dtype=np.int64)
        self._stack = np.empty(n, dtype=np.int64)
        self.cost[roots] = 0.0
        # lattice points of the tree in square buckets of _BUCKET points, for steering
        n_points = graph.ni * graph.nj
        nbi, nbj = -(-graph.ni // _BUCKET), -(-graph.nj // _BUCKET)
        self.point_rep = np.full(n_points, -1, dtype=np.int64)  # first tree state at the point
        self.bucket_head = np.full(nbi * nbj, -1, dtype=np.int64)
        self.point_next = np.full(n_points, -1, dtype=np.int64)
        self.dims = np.array([graph.ni, graph.n_shapes, _BUCKET, nbi, nbj], dtype=np.int64)
        for r in roots.tolist():
            K.index_point(r, self.arrays())

    @property
    def size(self) -> int:
        """Number of states in the tree."""
        return int(self._size[0])

    @property
    def nodes(self) -> NDArray[np.int64]:
        """Ids of the states in the tree, in the order they joined."""
        return self._nodes[: self.size]

    def arrays(self) -> tuple[NDArray, ...]:
        """The kernel's ``tree`` tuple."""
        return (self.cost, self.parent, self.via, self.first, self.next, self.prev,
                self._nodes, self._size, self._stack, self.point_rep, self.bucket_head,
                self.point_next, self.dims)  # fmt: skip

    def path(self, node: int) -> tuple[list[int], list[int]]:
        nodes, prims = [node], []
        while self.parent[node] >= 0:
            prims.append(int(self.via[node]))
            node = int(self.parent[node])
            nodes.append(node)
        return nodes[::-1], prims[::-1]


@register_planner(
    "rrtstar-mp",
    RRTStarMPConfig,
    summary="RRT*-MP: kinodynamic RRT* over the wheelchair's optimal motion-primitive lattice",
)
class RRTStarMP:
    """RRT* with a motion-primitive library (see the module docstring).

    Examples
    --------
    >>> import numpy as np
    >>> from crowdplan.maps.grid import OccupancyGrid
    >>> grid = OccupancyGrid(np.zeros((40, 60), np.int8), resolution=0.05)
    >>> problem = Problem(grid, start=(0.325, 0.925, 0.0), goal=(2.125, 0.925, 0.0),
    ...                   max_iterations=300)
    >>> r = RRTStarMP().plan(problem)
    >>> r.stats.extra["states"][-1, :2].round(3).tolist()
    [2.125, 0.925]
    """

    name = "rrtstar-mp"

    def __init__(self, config: RRTStarMPConfig | None = None) -> None:
        self.config = config if config is not None else RRTStarMPConfig()

    def plan(self, problem: Problem) -> PlanResult:
        """Solve ``problem``; raise a :class:`crowdplan.core.PlanningError` subclass if not."""
        t0 = time.perf_counter()
        cfg = self.config
        library = get_library(cfg.library)
        library.check_grid(problem.grid)  # a wrong library is reported before anything else
        problem.check_endpoints()
        graph = LatticeGraph.from_problem(problem, library, cfg.cost_field_weight)
        roots, goals, info = graph.endpoints(cfg.heading_tolerance)
        tree, best, history, iterations = self._grow(graph, roots, goals, t0)
        if best < 0:
            budget = f"{problem.time_limit:g} s" if problem.time_limit is not None else "the budget"
            raise PlannerTimedOut(
                f"RRT*-MP found no path from start ({problem.start[0]:g}, {problem.start[1]:g}) "
                f"to goal ({problem.goal[0]:g}, {problem.goal[1]:g}) in {iterations} iterations "
                f"({budget}); the tree holds {tree.size} states"
            )
        nodes, prims = tree.path(best)
        info["history"] = np.array(history).reshape(-1, 3)
        info["cost_over_time"] = [(float(t), float(c)) for t, _, c in info["history"]]
        if cfg.record_tree:
            info["tree"] = _plan_tree(graph, tree)
        return lattice_path_result(
            graph, nodes, prims, self.name, t0, iterations, 0, tree.size, info, cfg.substeps
        )

    def _grow(
        self, graph: LatticeGraph, roots: NDArray[np.int64], goals: NDArray[np.int64], t0: float
    ) -> tuple[_Tree, int, list[tuple[float, int, float]], int]:
        """Run the iterations; return the tree, the best goal node (-1: none) and the history.

        The iterations run in :func:`~crowdplan.planners.lattice_kernel.rrt_run`, in
        chunks between looks at the clock; the kernel returns at every
        improvement of the solution, so the history's times are exact.
        """
        cfg, problem = self.config, graph.problem
        K.rrt_seed(_kernel_seed(problem.seed))
        tree = _Tree(graph, roots)
        max_it = problem.max_iterations
        if max_it is None:
            max_it = cfg.max_iterations if problem.time_limit is None else np.iinfo(np.int64).max
        deadline = None if problem.time_limit is None else t0 + problem.time_limit
        free_points = np.flatnonzero(graph.node_free.ravel()).astype(np.int64)
        si, sj, _ = graph.decode(roots[:1])
        gi, gj, _ = graph.decode(goals[:1])
        start_xy = graph.local_xy(si, sj).reshape(2)
        goal_xy = graph.local_xy(gi, gj).reshape(2)
        history: list[tuple[float, int, float]] = []
        best, best_cost = -1, math.inf
        best_path = np.zeros(1, dtype=np.int64)  # nodes of the best path, for path_bias
        n_best = 0
        opts = (float(cfg.goal_bias), float(cfg.expand_bias), float(cfg.path_bias),
                float(cfg.frontier_bias), int(cfg.expand_tournament),
                bool(cfg.informed), float(cfg.steer_bias))  # fmt: skip
        degree = max(graph.out_packed.max_degree, 1)
        out_nodes = np.empty(degree, dtype=np.int64)
        out_prims = np.empty(degree, dtype=np.int64)
        out_cost = np.empty(degree)
        args = graph.kernel_args()
        mapargs = args[11:]
        tout = args[:11]
        tin = graph.kernel_args(forward=False)[:11]
        v_max = float(graph.library.config.model.v_max)
        geo = (graph.ni, graph.n_shapes, graph.m, float(graph.problem.grid.resolution),
               float(goal_xy[0]), float(goal_xy[1]), v_max)  # fmt: skip

        def update_best(it: int) -> None:
            nonlocal best, best_cost, best_path, n_best
            k = int(np.argmin(tree.cost[goals]))
            c = float(tree.cost[goals[k]])
            if c < best_cost:
                best, best_cost = int(goals[k]), c
                history.append((time.perf_counter() - t0, it, c))
                if cfg.path_bias > 0:
                    best_path = np.array(tree.path(best)[0], dtype=np.int64)
                    n_best = len(best_path)

        update_best(0)  # the start may already be a goal
        it = 0
        while it < max_it:
            if deadline is not None and time.perf_counter() > deadline:
                break
            end = min(max_it, it + _CHUNK)
            status, it = K.rrt_run(
                it, end, best_cost, opts, tree.arrays(), goals, free_points, best_path, n_best,
                float(start_xy[0]), float(start_xy[1]), _IMPROVE_RTOL, out_nodes, out_prims,
                out_cost, tin, tout, mapargs, geo,
            )  # fmt: skip
            if status == K.IMPROVED:
                update_best(it)
        return tree, best, history, it


def _kernel_seed(seed: int | None) -> int:
    """A 32-bit seed for the kernels' generator (fresh entropy for None)."""
    return int(np.random.SeedSequence(seed).generate_state(1)[0])


def _plan_tree(graph: LatticeGraph, tree: _Tree) -> PlanTree:
    """The tree as a :class:`PlanTree`: lattice states, and each edge's primitive as a curve."""
    return primitive_tree(graph, tree.nodes, tree.parent, tree.via)
