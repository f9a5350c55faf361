"""Lattice A* over a motion-primitive graph, and the graph that RRT*-MP shares with it.

Nodes are lattice states ``(i, j, heading, speed)`` of a
:class:`~crowdplan.planners.primitives.PrimitiveLibrary` laid on the map (point
``(i, j)`` is the centre of cell ``(m i, m j)``, ``m`` cells per lattice step);
the edges out of a node are the library's primitives that start in its shape.
An edge is free when none of its touched cells is set in
:meth:`Problem.blocked` (the disc footprint's test; off the map is blocked); it
costs ``J + cost_field_weight * sum(field[cell] * length_in_cell)``, ``J`` the
primitive's time-plus-effort cost in seconds.

The start and the goal are snapped to the nearest lattice point, at rest (snap
distances in ``stats.extra``); a start yaw snaps to the nearest heading, a goal
yaw must be within ``heading_tolerance`` of one (else
:class:`~crowdplan.core.InvalidArgument`); a missing yaw accepts every heading.
A* with the heuristic ``distance / v_max`` (admissible and consistent: every
edge costs at least its duration) returns the optimum on the graph; the loop is
a numba kernel (:func:`~crowdplan.planners.lattice_kernel.astar_run`);
``problem.max_iterations`` caps expansions, ``problem.time_limit`` the wall time
(:class:`PlannerTimedOut`).

Results: dense samples of the trajectory in ``positions`` / ``yaw`` / ``time``
and ``stats.extra["trajectory"]``, the joints' states, the controls and the
primitive cost in ``stats.extra``; ``cost.length`` is the arc length,
``cost.crowd`` the weighted crowd part, ``cost.total`` what was minimised.
The graph, endpoints, search and result fields in full:
``docs/design/primitives-and-lattice.md``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from crowdplan.core import (
    GoalOccupied,
    InvalidArgument,
    NoValidPathFound,
    PlannerTimedOut,
    StartOccupied,
)
from crowdplan.core.fields import integer, nonnegative, validate
from crowdplan.planners import lattice_kernel as K
from crowdplan.planners.base import (
    CostBreakdown,
    PlanResult,
    PlanStats,
    PlanTree,
    Problem,
    register_planner,
)
from crowdplan.planners.lattice_kernel import PackedTemplates, pack
from crowdplan.planners.primitives import PrimitiveLibrary, get_library

# Expansions per kernel call: the wall clock is read between calls (a few ms each).
_CHUNK = 2048

__all__ = [
    "LatticeAStar",
    "LatticeAStarConfig",
    "LatticeGraph",
    "lattice_path_result",
    "primitive_tree",
]


@dataclass(frozen=True)
class _Template:
    """Edges of one shape in one direction, relative to the anchor node's cell."""

    prims: NDArray[np.int64]  # primitive ids
    di: NDArray[np.int64]  # lattice offset of the other node (signed for the direction)
    dj: NDArray[np.int64]
    other_shape: NDArray[np.int64]
    base_cost: NDArray[np.float64]  # J
    touch: NDArray[np.int64]  # flat cell offsets, concatenated
    touch_seg: NDArray[np.int64]  # start of each primitive's run in ``touch``
    centre: NDArray[np.int64]
    centre_len: NDArray[np.float64]
    centre_seg: NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class LatticeGraph:
    """The primitive graph of ``library`` on ``problem``'s map (see the module docstring).

    Build with :meth:`from_problem`.
    """

    library: PrimitiveLibrary
    problem: Problem
    cost_field_weight: float
    m: int
    ni: int
    nj: int
    n_shapes: int
    pad: int
    wp: int
    blocked: NDArray[np.bool_]  # padded, flat
    field: NDArray[np.float64] | None  # padded, flat, per metre
    node_free: NDArray[np.bool_]  # (nj, ni): lattice point's cell free
    out_t: list[_Template] = field(repr=False)
    in_t: list[_Template] = field(repr=False)
    out_packed: PackedTemplates = field(repr=False)
    in_packed: PackedTemplates = field(repr=False)

    @classmethod
    def from_problem(
        cls, problem: Problem, library: PrimitiveLibrary, cost_field_weight: float = 1.0
    ) -> LatticeGraph:
        """Lay ``library`` on ``problem.grid``; raise ``LibraryMismatch`` on another resolution."""
        if not (math.isfinite(cost_field_weight) and cost_field_weight >= 0):
            raise InvalidArgument(f"cost_field_weight must be >= 0, got {cost_field_weight!r}")
        grid = problem.grid
        library.check_grid(grid)
        lat = library.config.lattice
        m = lat.cells_per_step
        h, w = grid.shape
        ni, nj = (w - 1) // m + 1, (h - 1) // m + 1
        keys = library.keys
        # the largest offset of any cell from either end of its primitive
        reach = np.abs(library.touch_cells).max(initial=0)
        reach += m * int(np.abs(keys[:, 2:4]).max(initial=0))
        pad = int(reach) + 1
        wp = w + 2 * pad
        blocked = np.pad(problem.blocked(), pad, constant_values=True)
        fld = None
        if problem.cost is not None and cost_field_weight > 0:
            fld = np.pad(problem.cost, pad, constant_values=0.0).ravel()
        node_free = ~problem.blocked()[::m, ::m][:nj, :ni]
        out_t, in_t = [], []
        for s in range(lat.n_shapes):
            out_t.append(_template(library, library.outgoing(s), wp, m, forward=True))
            in_t.append(_template(library, library.incoming(s), wp, m, forward=False))
        return cls(
            library, problem, float(cost_field_weight), m, ni, nj, lat.n_shapes, pad, wp,
            blocked.ravel(), fld, node_free, out_t, in_t, pack(out_t), pack(in_t),
        )  # fmt: skip

    def kernel_args(self, forward: bool = True) -> tuple:
        """The templates and map arguments of :mod:`lattice_kernel`'s kernels, in their order."""
        packed = self.out_packed if forward else self.in_packed
        fld = self.field if self.field is not None else np.zeros(1)
        return (
            *packed.arrays(), self.blocked, fld, self.field is not None, self.cost_field_weight,
            self.ni, self.nj, self.n_shapes, self.m, self.pad, self.wp,
        )  # fmt: skip

    # ---- ids
    @property
    def n_states(self) -> int:
        """Number of lattice states on the map."""
        return self.ni * self.nj * self.n_shapes

    def decode(self, sid: int | NDArray[np.int64]) -> tuple:
        """``(i, j, shape)`` of state ids."""
        p, s = np.divmod(sid, self.n_shapes)
        j, i = np.divmod(p, self.ni)
        return i, j, s

    def encode(self, i, j, s):
        """State ids of ``(i, j, shape)``."""
        return (j * self.ni + i) * self.n_shapes + s

    def local_xy(self, i, j) -> NDArray[np.float64]:
        """Lattice points in the grid frame, metres (corner of cell (0, 0) at 0)."""
        res = self.problem.grid.resolution
        return np.stack(
            [(self.m * np.asarray(i) + 0.5) * res, (self.m * np.asarray(j) + 0.5) * res], -1
        )

    def world_xy(self, i, j) -> NDArray[np.float64]:
        """Lattice points in the map frame."""
        grid = self.problem.grid
        return grid.grid_to_world(self.local_xy(i, j).reshape(-1, 2) / grid.resolution)

    # ---- edges
    def edges(
        self, sid: int, forward: bool = True, known: NDArray[np.float64] | None = None
    ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
        """Free edges out of (``forward``) or into node ``sid``.

        Parameters
        ----------
        sid : int
            The anchor node.
        forward : bool
            Edges out of ``sid`` (True) or into it.
        known : ndarray, optional
            Per-state values (a tree's costs): if no node at the other end
            has a finite value, return no edges without checking any (a cheap
            early exit; otherwise all edges are returned).

        Returns
        -------
        prims, others, costs : ndarray
            Primitive ids, the node at the other end, and the edge costs.
        """
        i, j, s = (int(v) for v in self.decode(sid))
        t = self.out_t[s] if forward else self.in_t[s]
        oi, oj = i + t.di, j + t.dj
        inside = (oi >= 0) & (oi < self.ni) & (oj >= 0) & (oj < self.nj)
        if known is not None:
            ids = self.encode(oi[inside], oj[inside], t.other_shape[inside])
            if not np.isfinite(known[ids]).any():
                return t.prims[:0], t.prims[:0], t.base_cost[:0]
        if len(t.prims) == 0:
            return t.prims, t.prims, t.base_cost
        base = (self.m * j + self.pad) * self.wp + (self.m * i + self.pad)
        hit = np.logical_or.reduceat(self.blocked[base + t.touch], t.touch_seg)
        ok = ~hit & inside
        cost = t.base_cost
        if self.field is not None:
            crowd = np.add.reduceat(self.field[base + t.centre] * t.centre_len, t.centre_seg)
            cost = cost + self.cost_field_weight * crowd
        others = self.encode(oi[ok], oj[ok], t.other_shape[ok])
        return t.prims[ok], others, cost[ok]

    def crowd_of(self, prims: NDArray[np.int64], starts: NDArray[np.int64]) -> NDArray[np.float64]:
        """Weighted crowd cost of primitives ``prims`` taken from nodes ``starts``."""
        if self.field is None:
            return np.zeros(len(prims))
        lib = self.library
        out = np.empty(len(prims))
        for k, (p, sid) in enumerate(zip(prims.tolist(), starts.tolist())):
            i, j, _ = self.decode(sid)
            base = (self.m * int(j) + self.pad) * self.wp + (self.m * int(i) + self.pad)
            cells = lib.centre_cells[lib.centre_ptr[p] : lib.centre_ptr[p + 1]]
            lens = lib.centre_len[lib.centre_ptr[p] : lib.centre_ptr[p + 1]]
            out[k] = self.cost_field_weight * float(
                (self.field[base + cells[:, 1] * self.wp + cells[:, 0]] * lens).sum()
            )
        return out

    # ---- endpoints
    def endpoints(
        self, heading_tolerance: float
    ) -> tuple[NDArray[np.int64], NDArray[np.int64], dict[str, float]]:
        """Root ids, goal ids and the snap distances (see the module docstring)."""
        prob = self.problem
        grid = prob.grid
        lat = self.library.config.lattice
        angles = lat.heading_angles + grid.origin[2]
        roots = goals = None
        info: dict[str, float] = {}
        for pose, what, err in (
            (prob.start, "start", StartOccupied),
            (prob.goal, "goal", GoalOccupied),
        ):
            uv = grid.world_to_grid(pose[:2])[0]
            i, j = (round((c - 0.5) / self.m) for c in uv)
            i, j = min(max(i, 0), self.ni - 1), min(max(j, 0), self.nj - 1)
            snapped = self.world_xy(i, j)[0]
            info[f"{what}_snap_m"] = float(np.hypot(*(snapped - pose[:2])))
            if not self.node_free[j, i]:
                raise err(
                    f"{what} ({pose[0]:g}, {pose[1]:g}) snaps to lattice point ({snapped[0]:g}, "
                    f"{snapped[1]:g}), which is in collision for robot radius "
                    f"{prob.robot_radius:g} m on map {grid.name or '(unnamed)'}"
                )
            if len(pose) == 3:
                diff = np.abs((angles - pose[2] + np.pi) % (2 * np.pi) - np.pi)
                k = int(np.argmin(diff))
                info[f"{what}_heading_snap_rad"] = float(diff[k])
                if what == "goal" and diff[k] > heading_tolerance:
                    listed = ", ".join(f"{a:.6f}" for a in (angles + np.pi) % (2 * np.pi) - np.pi)
                    raise InvalidArgument(
                        f"goal heading {pose[2]:.6f} rad is not a lattice heading (nearest is "
                        f"{diff[k]:.3g} rad away, tolerance {heading_tolerance:g}); lattice "
                        f"headings in the map frame: {listed}"
                    )
                heads = np.array([k])
            else:
                heads = np.arange(lat.n_headings)
            ids = self.encode(i, j, heads * lat.n_speeds)  # speed index 0: at rest
            if what == "start":
                roots = np.asarray(ids, dtype=np.int64)
            else:
                goals = np.asarray(ids, dtype=np.int64)
        return roots, goals, info

    def heuristic(self, sids: NDArray[np.int64], goal_xy: NDArray[np.float64]) -> NDArray:
        """Lower bound ``distance / v_max`` of the cost from nodes to the goal point (local m)."""
        i, j, _ = self.decode(sids)
        d = self.local_xy(i, j) - goal_xy
        return np.hypot(d[..., 0], d[..., 1]) / self.library.config.model.v_max


def _template(
    lib: PrimitiveLibrary, prims: NDArray[np.int64], wp: int, m: int, forward: bool
) -> _Template:
    keys = lib.keys[prims]
    sign = 1 if forward else -1
    di, dj = sign * keys[:, 2], sign * keys[:, 3]
    other = lib.end_shape[prims] if forward else lib.start_shape[prims]
    shift = (
        np.zeros(len(prims), np.int64) if forward else -m * (keys[:, 3] * wp + keys[:, 2])
    )  # parent cell from z's cell

    def runs(ptr: NDArray, cells: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        counts = ptr[prims + 1] - ptr[prims]
        seg = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
        idx = np.repeat(ptr[prims] - seg, counts) + np.arange(counts.sum())
        flat = cells[idx, 1] * wp + cells[idx, 0] + np.repeat(shift, counts)
        return flat.astype(np.int64), seg, idx

    touch, tseg, _ = runs(lib.touch_ptr, lib.touch_cells)
    centre, cseg, cidx = runs(lib.centre_ptr, lib.centre_cells)
    return _Template(
        prims, di, dj, other, lib.cost[prims], touch, tseg, centre, lib.centre_len[cidx], cseg
    )


# ------------------------------------------------------------------ results
def lattice_path_result(
    graph: LatticeGraph,
    nodes: list[int],
    prims: list[int],
    planner: str,
    t0: float,
    iterations: int,
    expansions: int,
    tree_size: int,
    extra: dict | None = None,
    substeps: int = 4,
) -> PlanResult:
    """The :class:`PlanResult` of a node path ``nodes`` joined by primitives ``prims``."""
    lib, grid = graph.library, graph.problem.grid
    res = grid.resolution
    i, j, s = graph.decode(np.asarray(nodes, dtype=np.int64))
    xy = graph.local_xy(i, j).reshape(-1, 2)
    lat = lib.config.lattice
    head = lat.heading_angles[s // lat.n_speeds]
    speed = np.asarray(lat.speeds)[s % lat.n_speeds]
    times = np.concatenate([[0.0], np.cumsum(lib.duration[prims])]) if prims else np.zeros(1)
    pieces, ctrl = [], []
    for k, p in enumerate(prims):
        d = lib.sample(p, substeps)
        d[:, :2] += xy[k]
        tk = times[k] + np.linspace(0.0, lib.duration[p], len(d))
        pieces.append(np.column_stack([d, tk])[(1 if k else 0) :])
        n = lib.controls.shape[1]
        dt = lib.duration[p] / n
        ctrl.append(
            np.column_stack([times[k] + dt * np.arange(n), np.full(n, dt), lib.controls[p]])
        )
    if pieces:
        traj = np.vstack(pieces)
    else:
        traj = np.array([[xy[0, 0], xy[0, 1], head[0], 0.0, 0.0, 0.0]])
    yaw0 = grid.origin[2]
    traj[:, :2] = grid.grid_to_world(traj[:, :2] / res)
    traj[:, 2] = (traj[:, 2] + yaw0 + np.pi) % (2 * np.pi) - np.pi
    states = np.column_stack(
        [grid.grid_to_world(xy / res), (head + yaw0 + np.pi) % (2 * np.pi) - np.pi,
         speed, np.zeros(len(nodes)), times]
    )  # fmt: skip
    prim_arr = np.asarray(prims, dtype=np.int64)
    j_sum = float(lib.cost[prim_arr].sum()) if prims else 0.0
    crowd = float(graph.crowd_of(prim_arr, np.asarray(nodes[:-1], dtype=np.int64)).sum())
    info = {
        "trajectory": traj,
        "trajectory_columns": ["x", "y", "yaw", "v", "w", "t"],
        "states": states,
        "controls": np.vstack(ctrl) if ctrl else np.zeros((0, 4)),
        "controls_columns": ["t0", "dt", "a", "alpha"],
        "primitive_cost": j_sum,
        "duration": float(times[-1]),
        "primitive_ids": prim_arr,
        "lattice_nodes": np.asarray(nodes, dtype=np.int64),
    }
    info.update(extra or {})
    return PlanResult(
        positions=traj[:, :2],
        yaw=traj[:, 2],
        time=traj[:, 5],
        cost=CostBreakdown(
            length=float(lib.length[prim_arr].sum()) if prims else 0.0,
            crowd=crowd,
            total=j_sum + crowd,
        ),
        stats=PlanStats(
            planner=planner,
            time_s=time.perf_counter() - t0,
            iterations=iterations,
            expansions=expansions,
            tree_size=tree_size,
            seed=graph.problem.seed,
            extra=info,
        ),
    )


# ------------------------------------------------------------------ planner
@dataclass(frozen=True)
class LatticeAStarConfig:
    """Options of :class:`LatticeAStar`.

    Parameters
    ----------
    library : str, optional
        Path of a primitive library ``.npz``; the shipped default if None.
    cost_field_weight : float
        Seconds of the primitive cost ``J`` worth one unit of ``Problem.cost``'s
        integral (a metre of path for a crowd layer: ``1 / v_max`` prices it as a
        metre of detour at cruise speed), s/m; the field itself is already weighted.
    heading_tolerance : float
        Largest distance, radians, of a goal yaw from a lattice heading.
    substeps : int
        Samples per control interval in the returned trajectory.
    record_tree : bool
        Put the search tree (every generated state with its best parent
        primitive) in ``stats.extra["tree"]`` as a
        :class:`~crowdplan.planners.base.PlanTree` (``crowdplan plan --plot-tree``).
    """

    library: str | None = None
    cost_field_weight: float = nonnegative(1.0)
    heading_tolerance: float = nonnegative(1e-3, finite=False)
    substeps: int = integer(4, ge=1)
    record_tree: bool = False

    def __post_init__(self) -> None:
        validate(self)


@register_planner(
    "lattice-astar",
    LatticeAStarConfig,
    summary="A* over the wheelchair's motion-primitive lattice: optimal on the library's graph",
)
class LatticeAStar:
    """Optimal search over the primitive graph (see the module docstring).

    Examples
    --------
    >>> import numpy as np
    >>> from crowdplan.maps.grid import OccupancyGrid
    >>> grid = OccupancyGrid(np.zeros((40, 60), np.int8), resolution=0.05)
    >>> r = LatticeAStar().plan(Problem(grid, start=(0.325, 0.925, 0.0), goal=(2.125, 0.925, 0.0)))
    >>> r.stats.extra["states"][[0, -1], :2].round(3).tolist()
    [[0.325, 0.925], [2.125, 0.925]]
    """

    name = "lattice-astar"

    def __init__(self, config: LatticeAStarConfig | None = None) -> None:
        self.config = config if config is not None else LatticeAStarConfig()

    def plan(self, problem: Problem) -> PlanResult:
        """Solve ``problem``; raise a :class:`crowdplan.core.PlanningError` subclass if not."""
        t0 = time.perf_counter()
        library = get_library(self.config.library)
        library.check_grid(problem.grid)  # a wrong library is reported before anything else
        problem.check_endpoints()
        graph = LatticeGraph.from_problem(problem, library, self.config.cost_field_weight)
        roots, goals, info = graph.endpoints(self.config.heading_tolerance)
        nodes, prims, expansions, reached, search = self._search(graph, roots, goals, t0)
        info["goal_cost"] = reached
        if self.config.record_tree:
            parent, via = search
            info["tree"] = primitive_tree(graph, np.flatnonzero((parent >= 0) | (via == -2)),
                                          parent, via)  # fmt: skip
        return lattice_path_result(
            graph, nodes, prims, self.name, t0, expansions, expansions, expansions, info,
            self.config.substeps,
        )  # fmt: skip

    @staticmethod
    def _search(
        graph: LatticeGraph, roots: NDArray[np.int64], goals: NDArray[np.int64], t0: float
    ) -> tuple[list[int], list[int], int, float, tuple[NDArray, NDArray]]:
        problem = graph.problem
        n = graph.n_states
        g = np.full(n, np.inf)
        parent = np.full(n, -1, dtype=np.int64)
        via = np.full(n, -1, dtype=np.int64)
        via[roots] = -2  # marks the roots for the search tree (they have no parent)
        closed = np.zeros(n, dtype=np.bool_)
        is_goal = np.zeros(n, dtype=np.bool_)
        is_goal[goals] = True
        gi, gj, _ = graph.decode(goals[:1])
        goal_xy = graph.local_xy(gi, gj).reshape(2)
        g[roots] = 0.0
        # the heap starts as the roots sorted by (f, id): a valid heap
        f0 = graph.heuristic(roots, goal_xy)
        order = np.lexsort((roots, f0))
        size = max(1 << 14, 4 * len(roots) + 4 * graph.out_packed.max_degree)
        keys, heap = np.empty(size), np.empty(size, dtype=np.int64)
        keys[: len(roots)], heap[: len(roots)] = f0[order], roots[order]
        budget = (
            np.iinfo(np.int64).max if problem.max_iterations is None else problem.max_iterations
        )
        deadline = None if problem.time_limit is None else t0 + problem.time_limit
        args = (*graph.kernel_args(forward=True), graph.problem.grid.resolution,
                float(goal_xy[0]), float(goal_xy[1]), graph.library.config.model.v_max)  # fmt: skip
        n_heap, expansions = len(roots), 0
        while True:
            # chunks of expansions between looks at the clock
            status, u, n_heap, expansions = K.astar_run(
                g, parent, via, closed, is_goal, keys, heap, n_heap, expansions, budget,
                expansions + _CHUNK, *args,
            )  # fmt: skip
            if status == K.FOUND:
                return *_trace(parent, via, u), expansions, float(g[u]), (parent, via)
            if status == K.HEAP_FULL:
                keys = np.concatenate([keys, np.empty_like(keys)])
                heap = np.concatenate([heap, np.empty_like(heap)])
            elif status == K.BUDGET:
                raise PlannerTimedOut(
                    f"lattice A* expanded {budget} states (the budget) without reaching the goal"
                )
            elif status == K.EXHAUSTED:
                break
            if deadline is not None and time.perf_counter() > deadline:
                raise PlannerTimedOut(
                    f"lattice A* ran out of its {problem.time_limit:g} s budget after "
                    f"{expansions} expansions"
                )
        s = problem.start
        goal = problem.goal
        raise NoValidPathFound(
            f"no lattice path from start ({s[0]:g}, {s[1]:g}) to goal ({goal[0]:g}, {goal[1]:g}) "
            f"on map {problem.grid.name or '(unnamed)'} for robot radius "
            f"{problem.robot_radius:g} m ({expansions} states expanded)"
        )


def primitive_tree(
    graph: LatticeGraph, nodes: NDArray[np.int64], parent: NDArray[np.int64], via: NDArray[np.int64]
) -> PlanTree:
    """A tree over lattice states as a :class:`PlanTree` in the map frame.

    ``nodes`` are the state ids in the tree; ``parent`` and ``via`` (per
    state id) give each node's parent state and the primitive from it
    (``parent < 0`` for roots). Each edge's curve is its primitive's knot
    positions, translated to the parent's lattice point.
    """
    grid, lib = graph.problem.grid, graph.library
    index = np.full(graph.n_states, -1, dtype=np.int64)
    index[nodes] = np.arange(len(nodes))
    i, j, _ = graph.decode(nodes)
    local = graph.local_xy(i, j).reshape(-1, 2)
    children = nodes[parent[nodes] >= 0]
    edges = np.column_stack([index[parent[children]], index[children]])
    # knots are relative to the primitive's start lattice point, grid frame, metres
    curves = lib.knots[via[children], :, :2] + local[edges[:, 0], None, :]
    res = grid.resolution
    world = grid.grid_to_world(curves.reshape(-1, 2) / res).reshape(curves.shape)
    return PlanTree(grid.grid_to_world(local / res), edges, world)


def _trace(
    parent: NDArray[np.int64], via: NDArray[np.int64], node: int
) -> tuple[list[int], list[int]]:
    nodes, prims = [node], []
    while parent[node] >= 0:
        prims.append(int(via[node]))
        node = int(parent[node])
        nodes.append(node)
    return nodes[::-1], prims[::-1]
