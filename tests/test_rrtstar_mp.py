"""RRT*-MP and lattice A* on the primitive lattice: truth, optimality, costs, bad input."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from crowdplan.core import (
    GoalOccupied,
    InvalidArgument,
    NoValidPathFound,
    PlannerTimedOut,
    StartOccupied,
)
from crowdplan.maps.bundled import load_map
from crowdplan.maps.collision import DiscChecker
from crowdplan.maps.grid import OccupancyGrid
from crowdplan.maps.ros import load_ros_map
from crowdplan.maps.traversal import segment_integrals
from crowdplan.planners import primitives as P
from crowdplan.planners.base import Problem, make_planner
from crowdplan.planners.lattice_astar import LatticeAStar, LatticeAStarConfig, LatticeGraph
from crowdplan.planners.rrtstar_mp import RRTStarMP, RRTStarMPConfig

from .conftest import ROSMAPS_DIR

RADIUS = 0.35


@pytest.fixture(scope="module")
def station() -> OccupancyGrid:
    return load_map("station")


def _room(walls: bool = True) -> OccupancyGrid:
    """A 4 m x 3 m room at 0.05 m with a wall across the middle that leaves a gap."""
    data = np.zeros((60, 80), np.int8)
    data[[0, -1], :] = 100
    data[:, [0, -1]] = 100
    if walls:
        data[:38, 38:42] = 100
    return OccupancyGrid(data, resolution=0.05, name="room")


def _rhs(_t, s, a, alpha):
    return [s[3] * math.cos(s[2]), s[3] * math.sin(s[2]), s[4], a, alpha]


def _check_kinodynamic_truth(result, grid: OccupancyGrid) -> None:
    """Re-integrate the returned controls from the first state with an adaptive ODE solver."""
    extra = result.stats.extra
    states, controls = extra["states"], extra["controls"]
    model = P.default_library().config.model
    yaw0 = grid.origin[2]
    local = grid.world_to_grid(states[:, :2]) * grid.resolution
    s = np.array([local[0, 0], local[0, 1], states[0, 2] - yaw0, states[0, 3], 0.0])
    t = 0.0
    joint = 1
    tol = P.LIMIT_TOLERANCE
    for t0, dt, a, alpha in controls:
        assert t0 == pytest.approx(t, abs=1e-9)
        assert abs(a) <= model.a_max and abs(alpha) <= model.alpha_max
        sol = solve_ivp(_rhs, (0, dt), s, method="DOP853", rtol=1e-12, atol=1e-12, args=(a, alpha))
        s, t = sol.y[:, -1], t + dt
        assert model.v_min - tol <= s[3] <= model.v_max + tol
        assert abs(s[4]) <= model.omega_max + tol
        if joint < len(states) and abs(t - states[joint, 5]) < 1e-9:
            want = np.array([*local[joint], states[joint, 2] - yaw0, states[joint, 3], 0.0])
            err = np.abs(s - want)
            err[2] = abs((s[2] - want[2] + math.pi) % (2 * math.pi) - math.pi)
            assert err.max() < 1e-6, (joint, err)
            joint += 1
    assert joint == len(states)
    traj = extra["trajectory"]
    assert np.all(traj[:, 3] <= model.v_max + tol) and np.all(
        np.abs(traj[:, 4]) <= model.omega_max + tol
    )


def _independent_free(grid: OccupancyGrid, radius: float, result) -> bool:
    """Collision check from first principles: KD-tree of obstacle cell centres.

    Under the grid's inflation rule a disc centred in a cell collides when an
    obstacle cell centre (or a cell off the map) is within ``radius`` of that
    cell's centre. The trajectory is re-sampled every few millimetres.
    """
    lib = P.default_library()
    pts = []
    graph_states = result.stats.extra["states"]
    local = grid.world_to_grid(graph_states[:, :2]) * grid.resolution
    for k, p in enumerate(result.stats.extra["primitive_ids"].tolist()):
        dense = P.integrate_controls(lib.knots[p, 0], lib.controls[p], lib.duration[p], 32)
        pts.append(dense[:, :2] + local[k])
    if not pts:
        pts = [local]
    uv = np.vstack(pts) / grid.resolution
    cells = np.floor(uv).astype(int)
    h, w = grid.shape
    if np.any((cells < 0) | (cells >= [w, h])):
        return False
    obs = np.argwhere(np.pad(grid.obstacle_mask(), 1, constant_values=True))[:, ::-1] - 1
    d, _ = cKDTree(obs + 0.5).query(cells + 0.5)
    return bool(np.all(d * grid.resolution > radius))


def _station_queries(grid: OccupancyGrid, n: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    free = np.argwhere(~grid.inflated_mask(RADIUS))
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        a, b = free[rng.integers(len(free), size=2)]
        s, e = grid.cell_to_world([[a[1], a[0]], [b[1], b[0]]])
        if 3.0 < np.hypot(*(e - s)) < 7.0:
            out.append((s, e))
    return out


# ------------------------------------------------------------- truth
@pytest.mark.parametrize("planner", ["lattice-astar", "rrtstar-mp"])
def test_paths_are_kinodynamically_true_and_collision_free(planner, station):
    for k, (s, e) in enumerate(_station_queries(station, 2, seed=5)):
        problem = Problem(
            station, start=(*s, 0.3), goal=e, robot_radius=RADIUS, seed=k, max_iterations=60000
        )
        result = make_planner(planner).plan(problem)
        _check_kinodynamic_truth(result, station)
        assert _independent_free(station, RADIUS, result)
        assert DiscChecker(station, RADIUS).path_free(result.positions)
        states = result.stats.extra["states"]
        assert np.hypot(*(states[-1, :2] - e)) <= 0.3 / math.sqrt(2) + 1e-9
        assert states[0, 3] == 0.0 and states[-1, 3] == 0.0
        np.testing.assert_allclose(result.positions[[0, -1]], states[[0, -1], :2], atol=1e-9)
        assert result.time[-1] == pytest.approx(result.stats.extra["duration"])
        assert result.cost.total == pytest.approx(
            result.stats.extra["primitive_cost"] + result.cost.crowd
        )


def test_independent_check_catches_a_collision(station):
    # the same checker must reject a path the planner did not make safe
    problem = Problem(station, start=(2.0, 2.0), goal=(6.0, 2.0), robot_radius=RADIUS)
    result = LatticeAStar().plan(problem)
    assert _independent_free(station, RADIUS, result)
    assert not _independent_free(station, 3.0, result)


# ------------------------------------------------------------- optimality
def _full_graph_optimum(problem: Problem) -> float:
    """Shortest path over the whole primitive graph with scipy (no heuristic, no A*)."""
    graph = LatticeGraph.from_problem(problem, P.default_library())
    roots, goals, _ = graph.endpoints(1e-3)
    rows, cols, vals = [], [], []
    for sid in range(graph.n_states):
        i, j, _ = graph.decode(sid)
        if not graph.node_free[j, i]:
            continue
        _, others, cost = graph.edges(sid)
        rows += [sid] * len(others)
        cols += others.tolist()
        vals += cost.tolist()
    mat = csr_matrix((vals, (rows, cols)), shape=(graph.n_states, graph.n_states))
    dist = dijkstra(mat, indices=roots, min_only=True)
    return float(dist[goals].min())


def test_lattice_astar_is_optimal_on_the_primitive_graph():
    grid = _room()
    cost = np.zeros(grid.shape)
    cost[30:50, 10:30] = 2.0  # a crowded patch on the way
    problem = Problem(grid, start=(0.5, 0.5, 0.0), goal=(3.5, 0.5), robot_radius=0.2, cost=cost)
    result = LatticeAStar().plan(problem)
    assert result.cost.total == pytest.approx(_full_graph_optimum(problem), rel=1e-9)


def _cluttered_room(seed: int) -> tuple[OccupancyGrid, np.ndarray]:
    """The room with a few random boxes, and a random patchy crowd layer."""
    grid = _room()
    rng = np.random.default_rng(seed)
    data = grid.data.copy()
    for _ in range(4):
        y, x = rng.integers(5, 50), rng.integers(5, 70)
        data[y : y + rng.integers(3, 8), x : x + rng.integers(3, 8)] = 100
    cost = np.zeros(grid.shape)
    for _ in range(3):
        y, x = rng.integers(0, 50), rng.integers(0, 70)
        cost[y : y + 12, x : x + 12] = rng.uniform(0.5, 4.0)
    return OccupancyGrid(data, resolution=0.05, name=f"clutter{seed}"), cost


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_compiled_lattice_astar_matches_scipy_on_the_explicit_graph(seed):
    # the search runs in the numba kernel; scipy's Dijkstra on the graph built
    # edge by edge with the numpy evaluation is the oracle
    grid, cost = _cluttered_room(seed)
    free = np.argwhere(~grid.inflated_mask(0.2))
    free = free[(free % 6 == 0).all(axis=1)]  # cells of lattice points
    rng = np.random.default_rng(seed)
    solved = 0
    for _ in range(3):
        a, b = free[rng.choice(len(free), 2, replace=False)]
        s, e = grid.cell_to_world([[a[1], a[0]], [b[1], b[0]]])
        yaw = float(rng.choice(P.default_library().config.lattice.heading_angles))
        for layer in (None, cost):
            problem = Problem(grid, start=(*s, yaw), goal=e, robot_radius=0.2, cost=layer)
            want = _full_graph_optimum(problem)
            if not np.isfinite(want):
                with pytest.raises(NoValidPathFound):
                    LatticeAStar().plan(problem)
                continue
            result = LatticeAStar().plan(problem)
            assert result.cost.total == pytest.approx(want, rel=1e-9)
            assert result.stats.extra["goal_cost"] == pytest.approx(want, rel=1e-9)
            solved += 1
    assert solved >= 2  # the oracle was exercised on paths, not only on failures


def _heapq_lattice_astar(graph: LatticeGraph, roots, goals) -> tuple[float, int]:
    """The former pure-Python search (heapq over ``graph.edges``): cost and expansions."""
    import heapq

    n = graph.n_states
    g = np.full(n, np.inf)
    closed = np.zeros(n, bool)
    is_goal = np.zeros(n, bool)
    is_goal[goals] = True
    gi, gj, _ = graph.decode(goals[:1])
    goal_xy = graph.local_xy(gi, gj).reshape(2)
    g[roots] = 0.0
    heap = [(float(h), int(r)) for h, r in zip(graph.heuristic(roots, goal_xy), roots)]
    heapq.heapify(heap)
    expansions = 0
    while heap:
        _, u = heapq.heappop(heap)
        if closed[u]:
            continue
        closed[u] = True
        if is_goal[u]:
            return float(g[u]), expansions
        expansions += 1
        _, others, cost = graph.edges(u)
        ng = g[u] + cost
        better = (ng < g[others]) & ~closed[others]
        g[others[better]] = ng[better]
        for fv, v in zip((ng[better] + graph.heuristic(others[better], goal_xy)).tolist(),
                         others[better].tolist()):  # fmt: skip
            heapq.heappush(heap, (fv, v))
    return math.inf, expansions


def test_compiled_lattice_astar_matches_the_heapq_search_on_station(station):
    cost = np.zeros(station.shape)
    cost[station.shape[0] // 3 : station.shape[0] // 2, :] = 1.5
    for k, (s, e) in enumerate(_station_queries(station, 3, seed=11)):
        problem = Problem(station, start=(*s, 0.0), goal=e, robot_radius=RADIUS,
                          cost=cost if k % 2 else None)  # fmt: skip
        graph = LatticeGraph.from_problem(problem, P.default_library())
        roots, goals, _ = graph.endpoints(1e-3)
        want, expansions = _heapq_lattice_astar(graph, roots, goals)
        result = LatticeAStar().plan(problem)
        assert result.cost.total == pytest.approx(want, rel=1e-9)
        # same algorithm and tie order: the same states are expanded
        assert result.stats.expansions == expansions


def test_rrtstar_mp_converges_to_the_lattice_optimum():
    grid = _room()
    problem = Problem(
        grid, start=(0.5, 0.5, 0.0), goal=(3.5, 0.5, 0.0), robot_radius=0.2, max_iterations=30000
    )
    best = LatticeAStar().plan(problem).cost.total
    result = RRTStarMP().plan(problem)
    history = result.stats.extra["history"]
    assert np.all(np.diff(history[:, 2]) < 0)  # strictly improving
    assert history[-1, 2] == pytest.approx(result.cost.total)
    assert result.cost.total >= best * (1 - 1e-12)
    assert result.cost.total == pytest.approx(best, rel=1e-9)


def test_rrtstar_mp_is_deterministic_for_a_seed():
    grid = _room()
    kw = dict(start=(0.5, 0.5, 0.0), goal=(3.5, 0.5), robot_radius=0.2, max_iterations=3000)
    a = RRTStarMP().plan(Problem(grid, seed=4, **kw))
    b = RRTStarMP().plan(Problem(grid, seed=4, **kw))
    np.testing.assert_array_equal(a.positions, b.positions)
    assert a.stats.tree_size == b.stats.tree_size


# ------------------------------------------------------------------ crowd
def test_crowd_cost_is_the_line_integral_of_the_field():
    grid = _room(walls=False)
    rng = np.random.default_rng(0)
    cost = rng.uniform(0.0, 3.0, grid.shape)
    problem = Problem(grid, start=(0.5, 0.5, 0.0), goal=(3.5, 2.3), robot_radius=0.2, cost=cost)
    result = LatticeAStar(LatticeAStarConfig(cost_field_weight=2.0)).plan(problem)
    lib = P.default_library()
    states = result.stats.extra["states"]
    ref = 0.0
    for k, p in enumerate(result.stats.extra["primitive_ids"].tolist()):
        dense = P.integrate_controls(lib.knots[p, 0], lib.controls[p], lib.duration[p], 8)
        uv = (dense[:, :2] + states[k, :2]) / grid.resolution
        ref += float(segment_integrals(cost, uv[:-1], uv[1:]).sum()) * grid.resolution
    assert result.cost.crowd == pytest.approx(2.0 * ref, rel=1e-9)
    assert result.cost.length == pytest.approx(
        float(lib.length[result.stats.extra["primitive_ids"]].sum())
    )


def _crowd_integral(result, grid: OccupancyGrid, cost: np.ndarray) -> float:
    """Line integral of ``cost`` along a result's primitives, by the traversal kernel."""
    lib = P.default_library()
    states = result.stats.extra["states"]
    local = grid.world_to_grid(states[:, :2]) * grid.resolution
    total = 0.0
    for k, p in enumerate(result.stats.extra["primitive_ids"].tolist()):
        dense = P.integrate_controls(lib.knots[p, 0], lib.controls[p], lib.duration[p], 8)
        uv = (dense[:, :2] + local[k]) / grid.resolution
        total += float(segment_integrals(cost, uv[:-1], uv[1:]).sum()) * grid.resolution
    return total


def test_crowd_cost_moves_the_path_around_a_crowd():
    grid = _room(walls=False)
    cost = np.zeros(grid.shape)
    cost[20:40, 25:55] = 5.0  # a crowd across the straight line
    kw = dict(start=(0.475, 1.525, 0.0), goal=(3.475, 1.525, 0.0), robot_radius=0.2)
    plain = LatticeAStar().plan(Problem(grid, **kw))
    aware = LatticeAStar().plan(Problem(grid, cost=cost, **kw))
    assert plain.cost.crowd == 0.0
    through = _crowd_integral(plain, grid, cost)
    assert through > 5.0  # the plain path crosses the crowd
    assert aware.cost.crowd == pytest.approx(_crowd_integral(aware, grid, cost), rel=1e-9)
    assert aware.cost.crowd < 0.1 * through
    assert aware.cost.total <= plain.stats.extra["primitive_cost"] + through
    assert aware.stats.extra["primitive_cost"] > plain.stats.extra["primitive_cost"]


# --------------------------------------------------------------- real maps
def test_plans_on_a_real_ros_map():
    grid = load_ros_map(ROSMAPS_DIR / "turtlebot3_world.yaml")
    free = np.argwhere(~grid.inflated_mask(0.2))
    free = free[(free % 6 == 0).all(axis=1)]  # cells of lattice points
    s, e = grid.cell_to_world(free[[len(free) // 5, 4 * len(free) // 5]][:, ::-1])
    for planner in (LatticeAStar(), RRTStarMP()):
        problem = Problem(grid, start=s, goal=e, robot_radius=0.2, max_iterations=20000)
        result = planner.plan(problem)
        assert _independent_free(grid, 0.2, result)
        _check_kinodynamic_truth(result, grid)


def test_rotated_map_origin_rotates_the_lattice():
    data = _room().data
    grid = OccupancyGrid(data, resolution=0.05, origin=(1.0, 2.0, math.pi / 2), name="rotated")
    start = grid.grid_to_world([[12.5, 12.5]])[0]  # lattice points: 6 k + 0.5 cells
    goal = grid.grid_to_world([[72.5, 12.5]])[0]
    result = LatticeAStar().plan(
        Problem(grid, start=(*start, math.pi / 2), goal=goal, robot_radius=0.2)
    )
    np.testing.assert_allclose(result.positions[[0, -1]], [start, goal], atol=1e-9)
    assert result.yaw[0] == pytest.approx(math.pi / 2)
    assert _independent_free(grid, 0.2, result)
    _check_kinodynamic_truth(result, grid)


# ---------------------------------------------------------------- bad input
def test_library_for_another_resolution_is_a_clear_error():
    grid = load_ros_map(ROSMAPS_DIR / "willow-2010-02-18-0.10.yaml")
    problem = Problem(grid, start=(10.0, 10.0), goal=(12.0, 10.0))
    with pytest.raises(P.LibraryMismatch, match=r"built for map resolution 0\.05 m.*has 0\.1 m"):
        LatticeAStar().plan(problem)
    with pytest.raises(P.LibraryMismatch, match="resolution"):
        RRTStarMP().plan(problem)


def test_goal_heading_off_the_lattice_is_a_clear_error():
    problem = Problem(_room(), start=(0.5, 0.5, 0.0), goal=(3.5, 0.5, 0.3), robot_radius=0.2)
    for planner in (LatticeAStar(), RRTStarMP()):
        with pytest.raises(InvalidArgument, match=r"goal heading 0\.300000 rad is not a lattice"):
            planner.plan(problem)
    # atan(1/2) is a lattice heading
    ok = Problem(
        _room(), start=(0.5, 0.5, 0.0), goal=(3.5, 0.5, math.atan2(1, 2)), robot_radius=0.2
    )
    assert LatticeAStar().plan(ok).stats.extra["goal_heading_snap_rad"] < 1e-12


def test_start_or_goal_in_an_obstacle_is_a_clear_error():
    grid = _room()
    for planner in (LatticeAStar(), RRTStarMP()):
        with pytest.raises(StartOccupied, match="start"):
            planner.plan(Problem(grid, start=(2.0, 0.5), goal=(3.5, 0.5), robot_radius=0.2))
        with pytest.raises(GoalOccupied, match="goal"):
            planner.plan(Problem(grid, start=(0.5, 0.5), goal=(2.0, 1.0), robot_radius=0.2))
    # free itself, but its nearest lattice point is not
    with pytest.raises(StartOccupied, match="snaps to lattice point"):
        LatticeAStar().plan(Problem(grid, start=(1.68, 0.5), goal=(3.5, 0.5), robot_radius=0.2))


def test_impossible_budget_is_a_clear_error():
    problem = Problem(_room(), start=(0.5, 0.5, 0.0), goal=(3.5, 0.5), robot_radius=0.2,
                      max_iterations=5)  # fmt: skip
    with pytest.raises(PlannerTimedOut, match=r"RRT\*-MP found no path .* in 5 iterations"):
        RRTStarMP().plan(problem)
    with pytest.raises(PlannerTimedOut, match="expanded 5 states"):
        LatticeAStar().plan(problem)


def test_unreachable_goal_is_no_valid_path():
    grid = _room()
    data = grid.data.copy()
    data[:, 38:42] = 100  # close the gap
    closed = OccupancyGrid(data, resolution=0.05)
    with pytest.raises(NoValidPathFound, match="no lattice path"):
        LatticeAStar().plan(Problem(closed, start=(0.5, 0.5), goal=(3.5, 0.5), robot_radius=0.2))


def test_bad_options_are_refused():
    with pytest.raises(InvalidArgument, match="goal_bias"):
        RRTStarMPConfig(goal_bias=0.7, expand_bias=0.5)
    with pytest.raises(InvalidArgument, match="cost_field_weight"):
        LatticeAStarConfig(cost_field_weight=-1.0)
    with pytest.raises(InvalidArgument, match="no option"):
        make_planner("rrtstar-mp", radius=3)


def test_cost_over_time_matches_the_history_rows():
    from crowdplan.maps.bundled import load_map
    from crowdplan.planners import Problem, make_planner

    grid = load_map("station")
    problem = Problem(grid, (20.0, 1.5), (20.0, 6.0), robot_radius=0.35, max_iterations=3000)
    result = make_planner("rrtstar-mp").plan(problem)
    history = result.stats.extra["history"]
    pairs = result.stats.extra["cost_over_time"]
    assert len(pairs) == len(history) >= 1
    assert [c for _, c in pairs] == sorted((c for _, c in pairs), reverse=True)
    assert pairs[-1][1] == history[-1, 2]


# ------------------------------------------------------- sampling biases
@pytest.mark.parametrize(
    "options",
    [
        {"frontier_bias": 0.5},
        {"path_bias": 0.0, "steer_bias": 0.0},
        {"frontier_bias": 0.5, "path_bias": 0.3},
        {"steer_bias": 1.0, "path_bias": 0.0},
    ],
)
def test_sampling_biases_keep_the_trajectory_true_and_converge(options):
    grid = _room()
    problem = Problem(
        grid, start=(0.5, 0.5, 0.0), goal=(3.5, 0.5, 0.0), robot_radius=0.2, max_iterations=30000
    )
    best = LatticeAStar().plan(problem).cost.total
    result = RRTStarMP(RRTStarMPConfig(**options)).plan(problem)
    _check_kinodynamic_truth(result, grid)
    assert _independent_free(grid, 0.2, result)
    assert result.cost.total == pytest.approx(best, rel=1e-9)


def test_sampling_biases_change_the_samples():
    # same seed and budget: an option that is not wired in would give the same tree
    grid = _room()
    problem = Problem(
        grid, start=(0.5, 0.5, 0.0), goal=(3.5, 0.5, 0.0), robot_radius=0.2, max_iterations=3000
    )
    base = RRTStarMP().plan(problem).stats.extra["history"]
    for options in ({"frontier_bias": 1.0}, {"path_bias": 0.5}, {"steer_bias": 0.0}):
        other = RRTStarMP(RRTStarMPConfig(**options)).plan(problem).stats.extra["history"]
        assert other.shape != base.shape or not np.array_equal(other, base)


def test_sampling_bias_out_of_range_is_refused():
    for name in ("frontier_bias", "path_bias", "steer_bias"):
        with pytest.raises(InvalidArgument, match=name):
            RRTStarMPConfig(**{name: 1.5})


@pytest.mark.parametrize("options", [{}, {"path_bias": 0.3, "frontier_bias": 0.5}])
def test_compiled_tree_costs_are_the_sums_of_its_edges(options):
    # the kernel pushes cost changes down subtrees through linked child lists:
    # every node's cost must equal its parent's plus the edge's, recomputed
    # here with the numpy edge evaluation, and the child lists must match parent
    grid, cost = _cluttered_room(5)
    problem = Problem(grid, start=(0.325, 0.325, 0.0), goal=(3.625, 2.425), robot_radius=0.2,
                      cost=cost, max_iterations=20000, seed=3)  # fmt: skip
    graph = LatticeGraph.from_problem(problem, P.default_library())
    roots, goals, _ = graph.endpoints(1e-3)
    tree, best, history, _ = RRTStarMP(RRTStarMPConfig(**options))._grow(
        graph, roots, goals, time.perf_counter()
    )
    assert best >= 0 and len(history) >= 2  # it solved and rewired towards the goal
    nodes = tree.nodes
    assert len(np.unique(nodes)) == len(nodes)
    assert np.all(np.isfinite(tree.cost[nodes]))
    outside = np.setdiff1d(np.arange(graph.n_states), nodes)
    assert np.all(np.isinf(tree.cost[outside]))
    for z in nodes.tolist():
        p = int(tree.parent[z])
        if p < 0:
            assert z in roots and tree.cost[z] == 0.0
            continue
        prims, others, c = graph.edges(p)
        k = np.flatnonzero((others == z) & (prims == tree.via[z]))
        assert len(k) == 1  # a free edge of the graph
        assert tree.cost[z] == pytest.approx(tree.cost[p] + c[k[0]], rel=1e-9)
    for z in nodes.tolist():
        children, ch = [], int(tree.first[z])
        while ch >= 0:
            children.append(ch)
            ch = int(tree.next[ch])
        assert sorted(children) == sorted(np.flatnonzero(tree.parent == z).tolist())


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_steering_extends_the_nearest_tree_point_towards_the_sample(seed):
    # the bucket search must find the Euclidean nearest tree point (brute force
    # here), including points several buckets away and on the map's edges
    from crowdplan.planners import lattice_kernel as K

    grid = OccupancyGrid(np.zeros((300, 420), np.int8), resolution=0.05)
    problem = Problem(grid, start=(0.325, 0.325, 0.0), goal=(20.0, 14.0))
    graph = LatticeGraph.from_problem(problem, P.default_library())
    rng = np.random.default_rng(seed)
    members = rng.choice(graph.n_states, size=int(rng.integers(1, 40)), replace=False)
    from crowdplan.planners.rrtstar_mp import _Tree

    tree = _Tree(graph, members[:1])
    for z in members[1:].tolist():
        K.index_point(z, tree.arrays())
    pts = np.unique(members // graph.n_shapes)
    pj, pi = np.divmod(pts, graph.ni)
    for _ in range(50):
        qi, qj = int(rng.integers(graph.ni)), int(rng.integers(graph.nj))
        got = K._nearest_point(tree.arrays(), qi, qj)
        d2 = (pi - qi) ** 2 + (pj - qj) ** 2
        gj, gi = divmod(got, graph.ni)
        assert (gi - qi) ** 2 + (gj - qj) ** 2 == d2.min()
