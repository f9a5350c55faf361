"""RRTX (``crowdplan.planners.rrtx``) against independent references.

* Cost-to-goal: scipy's Dijkstra (``scipy.sparse.csgraph``) on the graph RRTX
  holds, with its current edge costs, after every obstacle / cost event:
  ``|g(v_bot) - D(v_bot)| <= epsilon * hops`` (exact for epsilon = 0), and, once
  the queue is drained, every node's ``g`` within 1e-9 for epsilon = 0, with the
  node-by-node repair and with the whole-graph recomputation of widespread changes.
* Tree invariants: acyclic, every node with a parent has a finite parent edge,
  no orphan left between events.
* Space-time: every edge has ``dt > 0`` and ``|dp| <= v_max dt``; after people
  move, every stored edge cost equals a fresh computation (so restricting the
  recomputation to edges near people missed none).
* Returned paths: collision-free by ``tests/oracles.py`` (scipy EDT + shapely),
  and their predicted-collision and proxemic integrals recomputed with
  ``PredictedOccupancy`` / ``proxemic_cost`` over all people, at the same fine
  step, equal the reported ones.
"""

from __future__ import annotations

import copy
import dataclasses
import itertools
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from crowdplan.core import GoalOccupied, InvalidArgument, NoValidPathFound
from crowdplan.costmaps.people_cost import PeopleCost
from crowdplan.costmaps.predicted import PredictedOccupancy
from crowdplan.costmaps.proxemics import proxemic_cost
from crowdplan.humans import LinearHumanModel, Pedestrians
from crowdplan.maps.grid import OccupancyGrid
from crowdplan.planners.base import Problem
from crowdplan.planners.rrtx import (
    ROOT,
    RRTX,
    GridIndex,
    PlaneSpace,
    RRTXConfig,
    RRTXPlanner,
    RRTXReplanner,
    SpaceTimeSpace,
)
from crowdplan.planners.rrtx import path as rrtx_path
from crowdplan.planners.rrtx import repair as rrtx_repair
from crowdplan.planners.rrtx import replanner as rrtx_replanner
from crowdplan.sim.rrtx_frame import plot_rrtx_frame
from tests.oracles import path_is_collision_free

RADIUS = 0.1


def walls_grid() -> OccupancyGrid:
    data = np.zeros((40, 60), np.int8)
    data[0:28, 20] = 100
    data[12:40, 40] = 100
    return OccupancyGrid(data, resolution=0.1, name="walls")


# ---------------------------------------------------------------- oracles
def edge_values(tree: RRTX, column: str = "cost") -> dict[tuple[int, int], float]:
    """``{(v, u): value}`` of one column of the tree's edge table, over the stored edges."""
    E = tree.edges
    rows = E.live_rows()
    values = getattr(E, column)[rows].tolist()
    return dict(zip(zip(E.v[rows].tolist(), E.u[rows].tolist()), values))


def dijkstra_cost_to_goal(tree: RRTX) -> np.ndarray:
    """Cost-to-goal of every node by scipy, on the edges RRTX holds (finite current costs).

    With a virtual root the goal nodes are the sources (their root edges cost 0,
    which a sparse matrix could not hold as an edge).
    """
    v, u, c = tree.graph_edges()
    keep = np.isfinite(c) & (u != ROOT if tree.virtual_root else True)
    # Reverse the edges: a search from the goal over u -> v gives cost-to-goal of v.
    n = tree.n
    graph = csr_matrix((c[keep], (u[keep], v[keep])), shape=(n, n))
    if tree.virtual_root:
        sources = [x for x in range(n) if tree.alive[x] and x != ROOT and tree.row(x, ROOT) >= 0]
        return dijkstra(graph, directed=True, indices=sources, min_only=True)
    return dijkstra(graph, directed=True, indices=ROOT)


def check_tree(tree: RRTX) -> None:
    """Acyclic; finite parent edges to live nodes; no parent kept by a deleted node (the
    children are read off the parents); no orphan left."""
    alive = np.flatnonzero(tree.alive[: tree.n])
    assert not tree.orphan[: tree.n].any()
    for v in alive:
        p = tree.parent[v]
        if p >= 0:
            assert tree.alive[p]
            assert np.isfinite(tree.edge_cost(v, p)), f"parent edge of {v} is blocked"
        seen, x = set(), v
        while x >= 0:
            assert x not in seen, f"cycle through {x}"
            seen.add(x)
            x = tree.parent[x]
    dead = ~tree.alive[: tree.n]
    assert np.all(tree.parent[: tree.n][dead] == -1)


def check_bot(tree: RRTX) -> None:
    d = dijkstra_cost_to_goal(tree)
    b = tree.v_bot
    assert b >= 0
    hops = len(tree.tree_path(b))
    if not np.isfinite(d[b]):
        assert tree.g[b] == np.inf
        return
    assert abs(tree.g[b] - d[b]) <= tree.eps * hops + 1e-9 * max(1.0, d[b])
    # The tree path's actual cost is a path in the same graph: never below the optimum.
    path = tree.tree_path(b)
    cost = sum(tree.edge_cost(a, c) for a, c in itertools.pairwise(path))
    assert cost >= d[b] - 1e-9 * max(1.0, d[b])


def drain(tree: RRTX) -> None:
    """``reduceInconsistency`` until the queue is empty (the robot's early stop off)."""
    bot, tree.v_bot = tree.v_bot, -1
    tree.reduce_inconsistency()
    tree.v_bot = bot


def check_every_node(tree: RRTX) -> None:
    """With the queue empty and epsilon = 0: every live node's g is its cost-to-goal."""
    assert not tree._qkey
    d = dijkstra_cost_to_goal(tree)
    alive = np.flatnonzero(tree.alive[: tree.n])
    if tree.virtual_root:  # the oracle's sources are the goal nodes, not the root
        alive = alive[alive != ROOT]
    g = tree.g[alive]
    assert np.array_equal(np.isinf(g), np.isinf(d[alive]))
    finite = np.isfinite(g)
    assert np.allclose(g[finite], d[alive][finite], rtol=1e-9, atol=1e-9)
    assert np.array_equal(tree.g[alive], tree.lmc[alive])


def plane_tree(epsilon: float, seed: int = 1, samples: int = 350) -> RRTX:
    space = PlaneSpace(walls_grid(), RADIUS)
    cfg = RRTXConfig(epsilon=epsilon, delta=0.8)
    tree = RRTX(space, [5.6, 3.6], cfg, np.random.default_rng(seed))
    tree.grow(samples)
    tree.set_robot([0.4, 0.4])
    return tree


_TREES: dict[float, RRTX] = {}


def cached_tree(epsilon: float) -> RRTX:
    if epsilon not in _TREES:
        _TREES[epsilon] = plane_tree(epsilon)
    return copy.deepcopy(_TREES[epsilon])


def apply_event(tree: RRTX, event: tuple, rng: np.random.Generator) -> None:
    kind = event[0]
    if kind == "add":
        tree.add_obstacle(event[1:3], event[3])
    elif kind == "remove" and tree.obstacles:
        tree.remove_obstacle(sorted(tree.obstacles)[event[1] % len(tree.obstacles)])
    elif kind == "move" and tree.obstacles:
        # Every obstacle shifts (like walking people), some by more than their size.
        shift = rng.normal(0.0, event[1], (len(tree.obstacles), 2))
        tree.move_obstacles(
            {
                oid: (tree.obstacles[oid][0] + d, tree.obstacles[oid][1])
                for oid, d in zip(sorted(tree.obstacles), shift)
            }
        )
    elif kind == "cost":
        base = edge_values(tree, "base")
        edges = sorted(base)
        pick = rng.choice(len(edges), size=min(event[1], len(edges)), replace=False)
        chosen = [edges[i] for i in pick]
        factors = rng.uniform(0.3, 3.0, size=len(chosen))
        tree.change_edge_costs(chosen, [base[e] * f for e, f in zip(chosen, factors)])


events = st.lists(
    st.one_of(
        st.tuples(
            st.just("add"),
            st.floats(0.3, 5.7),
            st.floats(0.3, 3.7),
            st.floats(0.1, 0.7),
        ),
        st.tuples(st.just("remove"), st.integers(0, 10)),
        st.tuples(st.just("move"), st.floats(0.05, 0.8)),
        st.tuples(st.just("cost"), st.integers(1, 300)),
    ),
    min_size=1,
    max_size=6,
)


# ---------------------------------------------------------------- plane
@pytest.mark.parametrize("epsilon", [0.0, 0.05])
def test_static_tree_matches_dijkstra(epsilon: float) -> None:
    tree = cached_tree(epsilon)
    check_tree(tree)
    check_bot(tree)
    assert tree.n_alive > 200


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    events=events,
    seed=st.integers(0, 2**16),
    epsilon=st.sampled_from([0.0, 0.05]),
    recompute=st.sampled_from([None, 0.0, 0.05]),
)
def test_events_keep_g_within_epsilon_of_dijkstra(events, seed, epsilon, recompute) -> None:
    """Node by node (None), always recomputed (0), or recomputed above 5% of the nodes."""
    tree = cached_tree(epsilon)
    tree.cfg = dataclasses.replace(tree.cfg, recompute_fraction=recompute)
    rng = np.random.default_rng(seed)
    for event in events:
        apply_event(tree, event, rng)
        check_tree(tree)
        check_bot(tree)
    if epsilon == 0.0:
        drain(tree)
        check_every_node(tree)
        check_tree(tree)


def test_widespread_cost_change_is_recomputed_and_matches_the_repair() -> None:
    """Every edge's cost changes: above the fraction the batch is one Dijkstra, below it
    the node-by-node repair; both end at the same cost-to-goal (epsilon = 0)."""
    rng = np.random.default_rng(4)
    edges = sorted(edge_values(cached_tree(0.0)))
    factors = rng.uniform(0.3, 3.0, len(edges))
    trees = {}
    for fraction in (0.2, None):
        tree = cached_tree(0.0)
        tree.cfg = dataclasses.replace(tree.cfg, recompute_fraction=fraction)
        base = edge_values(tree, "base")
        tree.change_edge_costs(edges, [base[e] * f for e, f in zip(edges, factors)])
        drain(tree)
        check_tree(tree)
        check_every_node(tree)
        trees[fraction] = tree
    assert trees[0.2].counters.recomputed == trees[0.2].n_alive
    assert trees[None].counters.recomputed == 0
    alive = trees[None].alive[: trees[None].n]
    g_recomputed, g_repaired = trees[0.2].g[: len(alive)][alive], trees[None].g[: len(alive)][alive]
    assert np.allclose(g_recomputed, g_repaired, rtol=1e-9, atol=1e-12)
    # A change on one edge stays below the fraction: repaired node by node.
    tree = trees[0.2]
    e, c = next(iter(edge_values(tree, "base").items()))
    tree.change_edge_costs([e], [c * 1.01])
    assert tree.counters.recomputed == tree.n_alive


def test_moving_obstacles_across_the_trunk_recompute_and_match_the_repair() -> None:
    """Discs moved onto the tree path: above the fraction one search (here a partial one:
    the adds left the tree exact), below it the paper's order (restores, then blocks); the
    same cost-to-goal (epsilon = 0)."""
    trees = {}
    for fraction in (0.0, None):
        tree = cached_tree(0.0)
        tree.cfg = dataclasses.replace(tree.cfg, recompute_fraction=fraction)
        path = tree.tree_path(tree.v_bot)
        ids = [tree.add_obstacle(tree.X[path[k]] + 0.4, 0.2) for k in (1, len(path) // 2)]
        before = dataclasses.replace(tree.counters)
        tree.move_obstacles({oid: (tree.X[path[k]], 0.25) for oid, k in zip(ids, (1, 3))})
        drain(tree)
        check_tree(tree)
        check_every_node(tree)
        trees[fraction] = (tree, before)
    (fast, before_fast), (slow, _) = trees[0.0], trees[None]
    assert fast.counters.recomputed == before_fast.recomputed
    assert 0 < fast.counters.repaired - before_fast.repaired < fast.n_alive
    assert slow.counters.recomputed == slow.counters.repaired == 0
    # The same costs (the repair also culls long running edges: a subset of the edges).
    slow_costs, fast_costs = edge_values(slow), edge_values(fast)
    assert slow_costs.keys() <= fast_costs.keys()
    assert all(fast_costs[e] == c for e, c in slow_costs.items())
    assert fast.g[fast.v_bot] == pytest.approx(slow.g[slow.v_bot], rel=1e-12)


@pytest.mark.parametrize("epsilon", [0.0, 0.05])
def test_widespread_moves_of_an_exact_tree_are_repaired_by_a_partial_search(
    epsilon, monkeypatch
) -> None:
    """Fraction 0: every move is one search. The first (the grown tree is only
    epsilon-consistent) is a whole recompute, the next ones repair the changed part only
    (RRTX.repair); every node's cost-to-goal stays exact. Growth (node by node) makes the
    tree inexact again: the next move is a whole recompute. (The cap on the nodes a
    partial search may have to recost is lifted here; with a cap of 0 every move is a
    whole recompute.)"""
    monkeypatch.setattr(rrtx_repair, "_REPAIR_MAX_REGION", 1.0)
    estimates = []  # what _repair_region said before each partial search
    estimate = RRTX._repair_region
    monkeypatch.setattr(
        RRTX, "_repair_region", lambda *a: estimates.append(estimate(*a)) or estimates[-1]
    )
    tree = cached_tree(epsilon)
    path = tree.tree_path(tree.v_bot)
    ids = [tree.add_obstacle(tree.X[path[k]] + 0.4, 0.2) for k in (1, len(path) // 2)]
    tree.cfg = dataclasses.replace(tree.cfg, recompute_fraction=0.0)
    rng = np.random.default_rng(3)
    recomputes = []
    for step in range(8):
        if step == 5:
            tree.grow(30)
        before, repaired, asked = tree.counters.recomputed, tree.counters.repaired, len(estimates)
        apply_event(tree, ("move", 0.4), rng)
        recomputes.append(tree.counters.recomputed > before)
        if not recomputes[-1]:
            # A lower bound on the nodes the repair costs anew.
            assert len(estimates) == asked + 1
            assert 0 < estimates[-1] <= tree.counters.repaired - repaired
        check_tree(tree)
        check_every_node(tree)
    assert recomputes == [True, False, False, False, False, True, False, False]
    assert tree.counters.repaired > 0 and len(ids) == 2
    monkeypatch.setattr(rrtx_repair, "_REPAIR_MAX_REGION", 0.0)
    repaired = tree.counters.repaired
    for _ in range(2):
        apply_event(tree, ("move", 0.4), rng)
        check_every_node(tree)
    assert tree.counters.repaired == repaired


def test_discs_swapping_places_change_nothing() -> None:
    """Two equal discs on the tree path trade places in one move: every edge keeps its
    blocker count, so nothing is freed, blocked, orphaned or re-costed."""
    tree = cached_tree(0.0)
    path = tree.tree_path(tree.v_bot)
    spots = [tree.X[path[1]].copy(), tree.X[path[len(path) // 2]].copy()]
    ids = [tree.add_obstacle(c, 0.2) for c in spots]
    check_bot(tree)
    costs, g = edge_values(tree), tree.g[: tree.n].copy()
    blockers = tree.edges.blockers[tree.edges.live_rows()].copy()
    orphaned, rewired = tree.counters.orphaned, tree.counters.rewired
    tree.move_obstacles({ids[0]: (spots[1], 0.2), ids[1]: (spots[0], 0.2)})
    assert edge_values(tree) == costs and np.array_equal(tree.g[: tree.n], g)
    assert np.array_equal(tree.edges.blockers[tree.edges.live_rows()], blockers)
    assert (tree.counters.orphaned, tree.counters.rewired) == (orphaned, rewired)
    assert blockers.max() >= 1  # the discs do block edges


def test_change_edge_costs_ignores_pairs_not_stored_and_refuses_mismatched_costs() -> None:
    tree = cached_tree(0.0)
    (v, u), c = next(iter(edge_values(tree, "base").items()))
    missing = (v, v)  # no self-loops are stored
    assert tree.row(*missing) == -1
    tree.change_edge_costs([missing, (v, u)], [1.0, 2.0 * c])
    assert tree.edges.base[tree.row(v, u)] == 2.0 * c
    with pytest.raises(InvalidArgument, match="2 edges but 1 costs"):
        tree.change_edge_costs([missing, (v, u)], [1.0])
    with pytest.raises(KeyError):
        tree.edge_cost(*missing)
    check_tree(tree)
    check_bot(tree)


def test_blocking_the_path_orphans_and_repairs_and_removal_restores() -> None:
    tree = cached_tree(0.0)
    before = tree.g[tree.v_bot]
    path = tree.tree_path(tree.v_bot)
    mid = tree.X[path[len(path) // 2]]
    oid = tree.add_obstacle(mid, 0.3)
    assert tree.counters.orphaned > 0
    check_tree(tree)
    check_bot(tree)
    assert tree.g[tree.v_bot] > before  # the old path is blocked and was optimal
    tree.remove_obstacle(oid)
    check_tree(tree)
    check_bot(tree)
    assert tree.g[tree.v_bot] == pytest.approx(before, rel=1e-12)


def test_robot_reconnects_when_its_target_is_blocked() -> None:
    tree = cached_tree(0.0)
    old = tree.v_bot
    tree.add_obstacle(tree.X[old], 0.15)  # every edge at the target node is blocked
    tree.set_robot([0.4, 0.4])
    assert tree.v_bot != old
    assert np.isfinite(tree.g[tree.v_bot])
    assert tree.counters.reconnections >= 2


def _target_costing_everything(tree: RRTX, pose: np.ndarray) -> int:
    """``findNewTarget`` as written: every candidate of every ball costed, doubling
    until the ball is wider than the tree."""
    radius = tree.radius()
    if tree.v_bot >= 0 and tree.alive[tree.v_bot]:
        reach = float(np.linalg.norm(tree.space.key(pose) - tree.K[tree.v_bot]))
        radius = max(radius, min(reach, tree.cfg.delta))
    live = np.flatnonzero(tree.alive[: tree.n] & ~np.isnan(tree.K[: tree.n, 0]))
    extent = float(np.linalg.norm(tree.K[live].max(0) - tree.K[live].min(0)))
    while True:
        ids = tree.near(pose, radius)
        ids = ids[np.isfinite(tree.lmc[ids])]
        if len(ids):
            total = tree._robot_edge(pose, ids) + tree.lmc[ids]
            j = int(np.argmin(total))
            if np.isfinite(total[j]):
                return int(ids[j])
        if radius > extent + tree.cfg.delta:
            return -1
        radius *= 2.0


def test_new_target_is_the_one_costing_every_candidate_gives() -> None:
    """The search costs robot edges lazily (lower bound first, rings of the doubled
    balls only, the tree's extent only once a ball fails); the answer is the same."""
    tree = cached_tree(0.0)
    rng = np.random.default_rng(4)
    for c in rng.uniform(0.3, 1.7, (6, 2)):
        tree.add_obstacle(c, 0.12)
    poses = rng.uniform(0.0, 2.0, (80, 2))
    poses[:3] = [[0.1, 0.1], [1.0, 1.0], tree.obstacles[0][0]]  # the last one blocked
    found = [tree.find_new_target(p) for p in poses]
    assert found == [_target_costing_everything(tree, p) for p in poses]
    assert -1 in found and len(set(found)) > 10  # unreachable poses and many targets
    # No node within 1.2 m leads to the goal: the first balls hold nothing finite.
    near = np.flatnonzero(np.hypot(*(tree.X[: tree.n] - poses[1]).T) < 1.2)
    tree.lmc[near[near != ROOT]] = np.inf
    far = tree.find_new_target(poses[1])
    assert far == _target_costing_everything(tree, poses[1]) >= 0
    assert np.hypot(*(tree.X[far] - poses[1])) >= 1.2
    tree.lmc[:] = np.inf  # nothing leads to the goal: none, without doubling for ever
    assert tree.find_new_target(poses[1]) == -1


def test_cost_lower_bounds_never_exceed_the_costs() -> None:
    rng = np.random.default_rng(0)
    A = rng.uniform(0.1, 1.9, (200, 2))
    B = A + rng.normal(0.0, 0.3, (200, 2))
    layer = rng.uniform(0.0, 2.0, walls_grid().data.shape)
    crowded = PlaneSpace(walls_grid(), RADIUS, cost_layer=layer)
    assert np.any(crowded.edge_costs(A, B)[0] > np.hypot(*(B - A).T))
    for space in (PlaneSpace(walls_grid(), RADIUS), crowded):
        assert np.all(space.cost_lower_bound(A, B) <= space.edge_costs(A, B)[0])
    negative = PlaneSpace(walls_grid(), RADIUS, cost_layer=layer - 1.0)
    assert np.all(negative.cost_lower_bound(A, B) == -np.inf)
    crowd = Pedestrians([1, 2], [[1.0, 1.0], [0.5, 1.5]], [[0.3, 0.0], [0.0, 0.0]])
    st_space = SpaceTimeSpace(walls_grid(), v_max=0.5,
                              people_cost=PeopleCost(crowd, 0.0, RADIUS))  # fmt: skip
    At = np.column_stack([A, rng.uniform(0.0, 5.0, 200)])
    Bt = np.column_stack([B, At[:, 2] + np.hypot(*(B - A).T) / 0.5 + rng.uniform(0, 1, 200)])
    cost = st_space.edge_costs(At, Bt)[0]
    assert np.all(st_space.cost_lower_bound(At, Bt) <= cost) and np.any(cost > Bt[:, 2] - At[:, 2])
    st_space.proxemic_weight = -1.0
    assert np.all(st_space.cost_lower_bound(At, Bt) == -np.inf)


def test_cull_keeps_the_parent_and_radius_shrinks() -> None:
    tree = cached_tree(0.05)
    r = tree.radius()
    assert r < tree.cfg.delta
    for v in np.flatnonzero(tree.alive[: tree.n]):
        tree.cull_neighbors(int(v), r)
        for u in tree.outr[v]:
            assert tree.edges.length[tree.row(v, u)] <= r or tree.parent[v] == u
    check_tree(tree)


@settings(max_examples=30, deadline=None)
@given(
    pts=st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), min_size=1, max_size=60),
    centre=st.tuples(st.floats(-6, 6), st.floats(-6, 6)),
    r=st.floats(0.0, 3.0),
    drop=st.integers(0, 59),
    scan_below=st.sampled_from([0, 4096]),  # the bucket walk, and the vectorised scan
)
def test_grid_index_ball_equals_brute_force(pts, centre, r, drop, scan_below) -> None:
    keys = np.array(pts, dtype=float)
    index = GridIndex(1.0, 2, scan_below=scan_below)
    for i, k in enumerate(keys):
        index.insert(i, k)
    alive = np.ones(len(keys), bool)
    if drop < len(keys):
        index.remove(drop, keys[drop])
        alive[drop] = False
    got = sorted(index.ball(centre, r, keys).tolist())
    d2 = np.sum((keys - np.array(centre)) ** 2, axis=1)
    assert got == np.flatnonzero(alive & (d2 <= r * r)).tolist()


@pytest.mark.parametrize("scan_below", [0, 4096])
def test_grid_index_ball_keeps_a_point_that_rounds_onto_the_sphere(scan_below) -> None:
    # c - r rounds up past this point, yet its squared distance is exactly r^2 in floats:
    # the ball must hold it (found by hypothesis at y = -2.2e-16, reconstructed here).
    c, r, y = 3.75924287040327, 2.738266731833165, 1.0209761385701046
    assert y < c - r and (y - c) ** 2 <= r * r
    keys = np.array([[0.0, y]])
    index = GridIndex(1.0, 2, scan_below=scan_below)
    index.insert(0, keys[0])
    assert index.ball([0.0, c], r, keys).tolist() == [0]


# -------------------------------------------------------- registry planner
def test_plan_plane_is_collision_free_and_reproducible() -> None:
    problem = Problem(
        walls_grid(), (0.4, 0.4), (5.6, 3.6), robot_radius=RADIUS, max_iterations=600, seed=5
    )
    planner = RRTXPlanner(RRTXConfig(delta=0.8))
    a, b = planner.plan(problem), planner.plan(problem)
    assert path_is_collision_free(problem.grid, a.positions, RADIUS)
    assert a.positions[0].tolist() == [0.4, 0.4] and a.positions[-1].tolist() == [5.6, 3.6]
    assert np.array_equal(a.positions, b.positions)
    assert a.cost.length >= np.hypot(5.2, 3.2)
    assert a.stats.planner == "rrtx" and a.stats.tree_size > 100


def test_plan_space_time_without_people() -> None:
    grid = OccupancyGrid(np.zeros((30, 50), np.int8), 0.1)
    cfg = RRTXConfig(space="xyt", time_horizon=20.0, delta=1.0)
    problem = Problem(grid, (0.5, 0.5), (4.5, 2.5), robot_radius=RADIUS, max_iterations=500)
    result = RRTXPlanner(cfg).plan(problem)
    dt, dp = np.diff(result.time), np.linalg.norm(np.diff(result.positions, axis=0), axis=1)
    assert np.all(dt > 0) and np.all(dp <= cfg.v_max * dt)
    assert result.cost.total == pytest.approx(result.time[-1])
    assert result.time[-1] >= np.hypot(4.0, 2.0) / cfg.v_max  # no faster than top speed


def test_plan_raises_when_goal_is_cut_off() -> None:
    data = np.zeros((20, 40), np.int8)
    data[:, 20] = 100
    problem = Problem(OccupancyGrid(data, 0.1), (0.5, 1.0), (3.5, 1.0), max_iterations=200)
    with pytest.raises(NoValidPathFound, match="rrtx found no path"):
        RRTXPlanner(RRTXConfig(delta=0.6)).plan(problem)


def test_config_is_validated() -> None:
    with pytest.raises(InvalidArgument, match="delta"):
        RRTXConfig(delta=0.0)
    with pytest.raises(InvalidArgument, match="space"):
        RRTXConfig(space="xyz")
    for slack in (0.9, math.inf, "2"):
        with pytest.raises(InvalidArgument, match="horizon_slack"):
            RRTXConfig(horizon_slack=slack)


# -------------------------------------------------------------- space-time
def crowd(t: float) -> Pedestrians:
    """Three people on straight lines; their true state at time t."""
    p0 = np.array([[3.0, 0.3], [6.0, 2.0], [4.5, 3.8]])
    v = np.array([[0.0, 0.9], [-0.8, 0.0], [0.3, -0.7]])
    return Pedestrians([1, 2, 3], p0 + t * v, v)


ST_CFG = RRTXConfig(
    epsilon=0.0,
    prediction_tolerance=0.0,  # a fresh prediction at every call: the oracles below use one
    delta=1.2,
    time_horizon=25.0,
    initial_samples=500,
    samples_per_update=40,
    probability_floor=0.0,
    proxemic_cutoff=1e-3,
    seed=3,
)


def run_replanner(steps: int = 6, cfg: RRTXConfig = ST_CFG):
    grid = OccupancyGrid(np.zeros((40, 80), np.int8), 0.1, name="hall")
    planner = RRTXReplanner(grid, goal=(7.3, 2.0), robot_radius=0.3, config=cfg)
    pose, t, out = np.array([0.5, 2.0, 0.0]), 0.0, []
    for _ in range(steps):
        path = planner.update(pose, crowd(t), t)
        out.append((t, path, crowd(t)))
        t += 1.0 / cfg.replan_rate
        x = np.interp(t, path.times, path.positions[:, 0])
        y = np.interp(t, path.times, path.positions[:, 1])
        pose = np.array([x, y, 0.0])
    return planner, out


@pytest.fixture(scope="module")
def replanned():
    return run_replanner()


def test_space_time_edges_go_forward_within_top_speed(replanned) -> None:
    planner, _ = replanned
    tree = planner.tree
    v, u, _ = tree.graph_edges()
    real = u != ROOT
    A, B = tree.X[v[real]], tree.X[u[real]]
    dt = B[:, 2] - A[:, 2]
    assert np.all(dt > 0)
    assert np.all(np.hypot(*(B[:, :2] - A[:, :2]).T) <= ST_CFG.v_max * dt)


def test_space_time_tree_matches_dijkstra_after_people_moved(replanned) -> None:
    planner, _ = replanned
    check_tree(planner.tree)
    check_bot(planner.tree)


def test_space_time_recomputed_tree_matches_dijkstra_after_people_moved() -> None:
    """The virtual root's zero-cost edges through the whole-graph recomputation: every
    batch recomputed (fraction 0); the tree and every node's cost-to-goal exact (after the
    last growth's queue is drained)."""
    planner, _ = run_replanner(cfg=dataclasses.replace(ST_CFG, recompute_fraction=0.0))
    tree = planner.tree
    assert tree.counters.recomputed > 0
    check_tree(tree)
    check_bot(tree)
    drain(tree)
    check_every_node(tree)
    goals = [v for v in range(tree.n) if tree.alive[v] and tree.row(v, ROOT) >= 0]
    assert goals and all(tree.parent[v] == ROOT and tree.g[v] == 0.0 for v in goals)


def test_every_edge_cost_is_current_after_people_moved(replanned) -> None:
    """Only edges near people were recomputed; none that changed was missed."""
    planner, _ = replanned
    tree = planner.tree
    base = edge_values(tree, "base")
    edges = [e for e in base if ROOT not in e]
    v = np.array([e[0] for e in edges])
    u = np.array([e[1] for e in edges])
    fresh, _ = tree.space.edge_costs(tree.X[v], tree.X[u])
    stored = np.array([base[e] for e in edges])
    assert np.allclose(stored, fresh, rtol=1e-12, atol=1e-12)
    assert tree.counters.edges_recomputed < len(edges) * (len(replanned[1]) - 1)


def test_path_parts_are_integrated_on_first_access_only(monkeypatch) -> None:
    """The report's fine integration runs when a path's parts are read, once, not during
    the update (what the tracker calls at 5 Hz)."""
    calls = []
    evaluate = rrtx_path._path_parts
    monkeypatch.setattr(rrtx_path, "_path_parts", lambda *a: calls.append(1) or evaluate(*a))
    planner = RRTXReplanner(
        OccupancyGrid(np.zeros((40, 80), np.int8), 0.1), goal=(7.3, 2.0), robot_radius=0.3,
        config=ST_CFG,
    )  # fmt: skip
    path = planner.update([0.5, 2.0, 0.0], crowd(0.0), 0.0)
    assert calls == []
    first = path.cost
    assert calls == [1] and path.prediction + path.proxemic > 0 and path.cost == first
    assert calls == [1] and path.parts is path.parts


def test_states_in_the_past_are_pruned(replanned) -> None:
    planner, out = replanned
    t_last = out[-1][0]
    tree = planner.tree
    live = np.flatnonzero(tree.alive[: tree.n])
    live = live[live != ROOT]
    assert tree.X[live, 2].min() >= t_last
    assert tree.counters.pruned > 0


def test_returned_paths_are_valid_and_their_costs_check_out(replanned) -> None:
    planner, out = replanned
    model = LinearHumanModel(speed="observed", noise="continuous")
    for t, path, people in out:
        assert path.valid
        assert path.times[0] == t and path.positions[-1].tolist() == [7.3, 2.0]
        assert path_is_collision_free(planner.grid, path.positions, 0.3)
        dt = np.diff(path.times)
        assert np.all(dt > 0)
        assert np.all(np.linalg.norm(np.diff(path.positions, axis=0), axis=1) <= 0.55 * dt)
        occ = PredictedOccupancy(people, 0.3, model=model, t0=t, horizon=5.0)
        pred, prox = independent_integrals(
            path, occ, people, ST_CFG.report_dt, t, 5.0, ST_CFG.prediction_fade
        )
        assert path.prediction == pytest.approx(pred, rel=1e-9, abs=1e-12)
        assert path.proxemic == pytest.approx(prox, rel=1e-9, abs=1e-12)
        total = path.duration + 10.0 * pred + 1.0 * prox
        assert path.cost == pytest.approx(total, rel=1e-9)


def independent_integrals(path, occ, people, step, t0, horizon, fade=np.inf):
    """Midpoint rule at ``step`` over every person, with the library's public models;
    past the horizon each sample is weighted by the linear fade (1 to 0 over ``fade`` s)."""
    pred = prox = 0.0
    for (p0, t_a), (p1, t_b) in zip(
        zip(path.positions[:-1], path.times[:-1]), zip(path.positions[1:], path.times[1:])
    ):
        k = max(1, int(np.ceil((t_b - t_a) / step - 1e-9)))
        frac = (np.arange(k) + 0.5) / k
        pts = p0 + frac[:, None] * (p1 - p0)
        ts = t_a + frac * (t_b - t_a)
        w = (t_b - t_a) / k
        fw = np.ones(k) if np.isinf(fade) else np.clip(1 - (ts - t0 - horizon) / fade, 0, 1)
        pred += float(np.sum(occ.at(pts, ts) * fw) * w)
        tau = np.clip(ts - t0, 0.0, horizon)
        best = np.zeros(k)
        for i in range(len(people)):
            mu = people.positions[i] + tau[:, None] * people.velocities[i]
            f = proxemic_cost(pts - mu, [[0.0, 0.0]], people.velocities[i : i + 1])
            best = np.maximum(best, np.where(f < ST_CFG.proxemic_cutoff, 0.0, f))
        prox += float(np.sum(best * fw) * w)
    return pred, prox


def test_people_cost_matches_predicted_occupancy_on_random_edges() -> None:
    rng = np.random.default_rng(0)
    people = Pedestrians(
        np.arange(12), rng.uniform(0, 8, (12, 2)), rng.normal(0, 0.8, (12, 2)), radii=0.3
    )
    pc = PeopleCost(people, t0=1.0, robot_radius=0.3, cost_dt=0.05, probability_floor=0.0)
    A = np.column_stack([rng.uniform(0, 8, (200, 2)), rng.uniform(1.0, 9.0, 200)])
    step = rng.uniform(-1, 1, (200, 2))
    B = np.column_stack([A[:, :2] + step, A[:, 2] + rng.uniform(1.0, 3.0, 200)])
    pred, _ = pc.integrals(A, B)
    seg, pts, ts, w = pc.samples(A, B)
    occ = PredictedOccupancy(people, 0.3, t0=1.0, horizon=5.0)
    expected = np.bincount(seg, occ.at(pts, ts) * w, minlength=len(A))
    assert np.allclose(pred, expected, rtol=1e-9, atol=1e-12)
    assert (pred > 0).sum() > 20  # the test touches people
    # With a floor, each skipped person-sample is provably below it.
    floored = PeopleCost(people, 1.0, 0.3, cost_dt=0.05, probability_floor=1e-3)
    err = np.abs(floored.integrals(A, B)[0] - pred)
    assert np.all(err <= 1e-3 * len(people) * (B[:, 2] - A[:, 2]) + 1e-12)


@pytest.mark.parametrize("speed", ["observed", 1.2])
def test_people_cost_matches_the_models_with_standing_people(speed) -> None:
    """Standing people take the isotropic branch (scipy's chi-square); a nominal
    walking speed moves the mean off the observed velocity: both against the public models,
    and the proxemic integral against ``proxemic_cost`` over every person."""
    rng = np.random.default_rng(4)
    n = 10
    vel = rng.normal(0, 0.8, (n, 2))
    vel[:3] = [[0.0, 0.0], [0.05, 0.0], [0.0, -0.15]]  # below the 0.2 m/s walking threshold
    people = Pedestrians(np.arange(n), rng.uniform(0, 6, (n, 2)), vel, radii=0.3)
    model = LinearHumanModel(speed=speed, noise="continuous")
    pc = PeopleCost(
        people, t0=1.0, robot_radius=0.3, cost_dt=0.05, probability_floor=0.0, model=model
    )
    A = np.column_stack([rng.uniform(0, 6, (150, 2)), rng.uniform(1.0, 8.0, 150)])
    B = np.column_stack(
        [A[:, :2] + rng.uniform(-1, 1, (150, 2)), A[:, 2] + rng.uniform(0.5, 3.0, 150)]
    )
    pred, prox = pc.integrals(A, B)
    seg, pts, ts, w = pc.samples(A, B)
    occ = PredictedOccupancy(people, 0.3, model=model, t0=1.0, horizon=5.0)
    expected = np.bincount(seg, occ.at(pts, ts) * w, minlength=len(A))
    assert np.allclose(pred, expected, rtol=1e-9, atol=1e-12)
    assert (pred > 0).sum() > 20
    means = model.predict(people, times=np.clip(ts - 1.0, 0.0, 5.0)).means  # (S, N, 2)
    f = np.zeros(len(ts))
    for i in range(n):
        fi = proxemic_cost(pts - means[:, i], [[0.0, 0.0]], people.velocities[i : i + 1])
        f = np.maximum(f, np.where(fi < pc.proxemic_cutoff, 0.0, fi))
    assert np.allclose(prox, np.bincount(seg, f * w, minlength=len(A)), rtol=1e-9, atol=1e-12)


def _two_leg_cost(space: SpaceTimeSpace, points: np.ndarray, v_max: float) -> float:
    """Cost of the polyline driven at top speed from t = 0, by the space's edge costs."""
    legs = np.hypot(*np.diff(points, axis=0).T)
    X = np.column_stack([points, np.concatenate([[0.0], np.cumsum(legs) / v_max])])
    return float(space.edge_costs(X[:-1], X[1:])[0].sum())


@pytest.mark.parametrize("seed", [0, 1])
def test_plan_goes_around_a_standing_person(seed) -> None:
    """One person stands on the straight line, close enough that the robot meets them while
    the prediction is still sharp. Reference: the best two-leg detour at top speed over a
    fine sweep of the passing offset, either side (an upper bound of the optimum). The plan
    must beat the straight line clearly and cost at most 20 % more than that detour (the
    sparse tree over (x, y, t) is not the optimum: 6 to 16 % above it over seeds 0-3)."""
    grid = OccupancyGrid(np.zeros((40, 60), np.int8), 0.1, name="hall 6 x 4")
    person = np.array([2.0, 2.0])
    people = Pedestrians([1], [person], [[0.0, 0.0]])
    start, goal = np.array([0.8, 2.0]), np.array([5.2, 2.0])
    cfg = RRTXConfig(seed=seed, time_horizon=20.0, initial_samples=1500, max_nodes=2000)
    planner = RRTXReplanner(grid, goal=goal, robot_radius=0.35, config=cfg)
    path = planner.update((*start, 0.0), people, 0.0)
    assert path.valid and path_is_collision_free(grid, path.positions, 0.35)
    space = planner.space
    passing = [person + np.array([0.0, off]) for off in np.linspace(0.5, 1.8, 53)]
    passing += [2 * person - p for p in passing]  # the other side
    detour = min(_two_leg_cost(space, np.array([start, p, goal]), cfg.v_max) for p in passing)
    straight = _two_leg_cost(space, np.array([start, goal]), cfg.v_max)
    assert detour < 0.7 * straight  # the scene does call for a detour
    assert path.cost < 0.8 * straight
    assert path.cost <= 1.2 * detour
    assert np.min(np.hypot(*(path.positions - person).T)) > 0.5  # it passes beside them


@settings(max_examples=40, deadline=None)
@given(
    pts=st.lists(
        st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-5, 5)), min_size=1, max_size=60
    ),
    lo=st.tuples(st.floats(-1e6, 5), st.floats(-1e6, 5), st.floats(-1e300, 5)),
    size=st.tuples(st.floats(0, 1e6), st.floats(0, 1e6), st.floats(0, 1e300)),
    scan_below=st.sampled_from([0, 4096]),
)
def test_grid_index_box_holds_every_point_inside(pts, lo, size, scan_below) -> None:
    """Small boxes read buckets, huge ones compare keys: either way nothing inside is missed."""
    keys = np.array(pts, dtype=float)
    index = GridIndex(1.0, 3, scan_below=scan_below)
    for i, k in enumerate(keys):
        index.insert(i, k)
    lo_a = np.array(lo)
    hi_a = np.minimum(lo_a + np.array(size), 1e300)
    got = set(index.box(lo_a, hi_a).tolist())
    inside = np.flatnonzero(np.all((keys >= lo_a) & (keys <= hi_a), axis=1))
    assert set(inside.tolist()) <= got
    assert got <= set(range(len(keys)))


def test_replanner_rejects_bad_input() -> None:
    grid = OccupancyGrid(np.zeros((20, 20), np.int8), 0.1)
    with pytest.raises(GoalOccupied):
        RRTXReplanner(grid, goal=(0.05, 0.05), robot_radius=0.3)
    planner = RRTXReplanner(grid, goal=(1.0, 1.0), robot_radius=0.1)
    with pytest.raises(InvalidArgument):
        planner.update([np.nan, 0.0, 0.0], None, 0.0)
    with pytest.raises(InvalidArgument, match="finite"):
        planner.update([0.5, 0.5, 0.0], None, np.inf)
    with pytest.raises(InvalidArgument, match="Pedestrians"):
        planner.update([0.5, 0.5, 0.0], np.array([[np.nan, 1.0, 0.0, 0.0]]), 0.0)
    with pytest.raises(InvalidArgument, match="non-finite"):  # NaN people cannot even be made
        Pedestrians([1], [[np.nan, 0.5]], [[0.0, 0.0]])
    assert planner.update([0.5, 0.5, 0.0], None, 1.0).valid
    with pytest.raises(InvalidArgument, match="backwards"):
        planner.update([0.5, 0.5, 0.0], None, 0.8)


SMALL_CFG = RRTXConfig(initial_samples=300, samples_per_update=20, time_horizon=30.0, seed=2)


def wall_grid() -> OccupancyGrid:
    data = np.zeros((40, 80), np.int8)
    data[10:30, 20:22] = 100  # a wall the robot can be put into
    return OccupancyGrid(data, 0.1, name="wall")


def test_goal_unreachable_within_the_horizon_holds_the_robot() -> None:
    """7 m at 0.55 m/s takes 12.7 s: with a 5 s window no path exists; documented: not valid,
    hold still for the window, no exception."""
    cfg = dataclasses.replace(SMALL_CFG, time_horizon=5.0)
    planner = RRTXReplanner(wall_grid(), goal=(7.5, 2.0), robot_radius=0.3, config=cfg)
    path = planner.update((0.5, 2.0, 0.0), None, 0.0)
    assert not path.valid
    assert path.positions.tolist() == [[0.5, 2.0], [0.5, 2.0]]
    assert path.times.tolist() == [0.0, 5.0]
    assert planner.tree.v_bot < 0  # no node with a finite cost to the goal in reach
    # Why, for the user: the static map's shortest path (round the wall, longer than the
    # 7 m straight line) against the reach of the window, 5 s at 0.55 m/s.
    reason = path.stats["reason"]
    length = float(reason.split(" is ")[1].split(" m")[0])
    assert length > 7.0 and "beyond the horizon's reach of 2.8 m (5 s at 0.55 m/s)" in reason


def test_horizon_slack_fits_the_window_to_the_goal() -> None:
    """The 5 s window of the test above, with ``horizon_slack``: the first update widens it
    to 1.5 times the static shortest path's time at v_max (A*'s path round the wall), and
    the goal is reached in it; the goal nodes span the widened window."""
    cfg = dataclasses.replace(SMALL_CFG, time_horizon=5.0, horizon_slack=1.5)
    grid = wall_grid()
    planner = RRTXReplanner(grid, goal=(7.5, 2.0), robot_radius=0.3, config=cfg)
    assert planner.time_horizon == 5.0  # until the first update
    path = planner.update((0.5, 2.0, 0.0), None, 0.0)
    length, _ = rrtx_replanner._static_length(grid, np.array([0.5, 2.0]), planner.goal, 0.3,
                                           "occupied")  # fmt: skip
    assert length > 7.0
    window = 1.5 * length / cfg.v_max
    assert planner.time_horizon == pytest.approx(window, rel=1e-12)
    assert path.stats["time_horizon"] == planner.time_horizon
    assert path.valid and path.positions[-1].tolist() == [7.5, 2.0]
    assert length / cfg.v_max <= path.times[-1] <= window
    goal_times = planner.tree.X[planner.tree.children_of(ROOT), 2]
    assert goal_times.max() == pytest.approx(np.floor(window / cfg.goal_dt) * cfg.goal_dt)
    # Later updates keep the window; a window already long enough is not changed.
    assert planner.update(path.positions[1], None, 0.2).stats["time_horizon"] == window
    roomy = RRTXReplanner(grid, (7.5, 2.0), 0.3, dataclasses.replace(cfg, time_horizon=60.0))
    assert roomy.update((0.5, 2.0, 0.0), None, 0.0).stats["time_horizon"] == 60.0


def test_one_shot_xyt_plan_fits_its_window_with_horizon_slack() -> None:
    problem = Problem(wall_grid(), (0.5, 2.0), (7.5, 2.0), robot_radius=0.3, seed=1)
    fixed = RRTXConfig(space="xyt", time_horizon=5.0, initial_samples=300)
    with pytest.raises(NoValidPathFound):
        RRTXPlanner(fixed).plan(problem)
    result = RRTXPlanner(dataclasses.replace(fixed, horizon_slack=1.5)).plan(problem)
    assert result.time is not None and result.time[-1] > 5.0
    assert result.positions[-1].tolist() == [7.5, 2.0]


def test_no_path_reason_names_a_goal_cut_off_on_the_static_map(monkeypatch) -> None:
    data = np.zeros((40, 80), np.int8)
    data[:, 40:42] = 100  # a wall across the whole room
    planner = RRTXReplanner(OccupancyGrid(data, 0.1), goal=(7.5, 2.0), robot_radius=0.3,
                            config=SMALL_CFG)  # fmt: skip
    calls = []
    search = rrtx_replanner._static_length
    monkeypatch.setattr(rrtx_replanner, "_static_length", lambda *a: calls.append(a) or search(*a))
    path = planner.update((0.5, 2.0, 0.0), None, 0.0)
    assert not path.valid
    assert path.stats["reason"].startswith("no path to the goal on the static map")
    # Within a metre of the pose the A* search is reused, farther away it is made again.
    assert planner.no_path_reason([1.0, 2.0]) == path.stats["reason"] and len(calls) == 1
    again = planner.no_path_reason([3.0, 2.0])
    assert again.startswith("no path to the goal") and "start (3, 2)" in again
    assert len(calls) == 2


def test_robot_state_off_the_tree_is_not_valid_then_reconnects() -> None:
    """In a wall, outside the map: no free motion joins the tree, so the path holds the robot
    and is not valid; back on free ground the next call reconnects to a valid path."""
    planner = RRTXReplanner(wall_grid(), goal=(7.5, 2.0), robot_radius=0.3, config=SMALL_CFG)
    assert planner.update((0.5, 2.0, 0.0), None, 0.0).valid
    for k, pose in enumerate([(2.1, 2.0), (-3.0, 2.0), (20.0, 20.0)]):
        path = planner.update((*pose, 0.0), None, 0.2 * (k + 1))
        assert not path.valid, pose
        assert path.positions.tolist() == [list(pose)] * 2
    before = planner.tree.counters.reconnections
    path = planner.update((0.7, 2.1, 0.0), None, 0.8)
    assert path.valid and path.positions[-1].tolist() == [7.5, 2.0]
    assert planner.tree.counters.reconnections > before
    assert path_is_collision_free(planner.grid, path.positions, 0.3)


def test_people_outside_the_map_are_accepted_and_cost_nothing_far_away() -> None:
    planner = RRTXReplanner(wall_grid(), goal=(7.5, 2.0), robot_radius=0.3, config=SMALL_CFG)
    far = Pedestrians([1, 2], [[-60.0, 2.0], [4.0, 90.0]], [[0.5, 0.0], [0.0, -1.0]])
    path = planner.update((0.5, 2.0, 0.0), far, 0.0)
    assert path.valid
    assert path.prediction == 0.0 and path.proxemic == 0.0
    # One just outside the map's edge, walking in across the robot's way, does cost.
    near = Pedestrians([3], [[4.0, -0.3]], [[0.0, 0.6]])
    path = planner.update((0.5, 2.0, 0.0), near, 0.2)
    assert path.valid and path.prediction + path.proxemic > 0


def test_plot_frame_draws_time_coloured_path_and_ellipses(replanned) -> None:
    import io

    planner, out = replanned
    t, path, people = out[-1]
    fig = plot_rrtx_frame(planner.grid, path, people, t=t, robot_radius=0.3, show_tree=planner.tree)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    assert buf.getvalue()[:4] == b"\x89PNG"
    ax = fig.axes[0]
    assert len(ax.patches) >= len(people)  # one predicted ellipse per person at least
    assert len(ax.collections) >= 1  # the time-coloured path


def test_space_time_space_admissibility() -> None:
    grid = OccupancyGrid(np.zeros((20, 20), np.int8), 0.1)
    sp = SpaceTimeSpace(grid, v_max=0.5)
    A = np.array([[0.5, 0.5, 1.0]] * 3)
    B = np.array([[0.5, 0.5, 1.0], [0.5, 0.5, 0.5], [0.9, 0.8, 2.0]])
    assert sp.admissible(A, B).tolist() == [False, False, True]


def crowd_turning(t: float) -> Pedestrians:
    """Three people on slow circles (0.03 rad/s): their predictions drift apart slowly."""
    p0 = np.array([[3.0, 0.3], [6.0, 2.0], [4.5, 3.8]])
    v0 = np.array([[0.0, 0.9], [-0.8, 0.0], [0.3, -0.7]])
    w = 0.03
    th0 = np.arctan2(v0[:, 1], v0[:, 0])
    speed = np.hypot(*v0.T)
    th = th0 + w * t
    pos = p0 + (speed / w)[:, None] * np.column_stack(
        [np.sin(th) - np.sin(th0), np.cos(th0) - np.cos(th)]
    )
    return Pedestrians([1, 2, 3], pos, speed[:, None] * np.column_stack([np.cos(th), np.sin(th)]))


def test_kept_prediction_stays_within_its_documented_bound() -> None:
    """With the default tolerance the replanner keeps its people prediction while it holds.
    At every call, checked independently with the public model: the prediction in use is
    at most ``prediction_max_age`` old, and every person's predicted mean, on a fine time
    grid up to the end of its horizon, lies within ``prediction_tolerance`` of the fresh
    prediction's. Both keeping and refreshing must happen; afterwards every edge cost is
    current for the prediction in use and g still matches Dijkstra."""
    cfg = dataclasses.replace(ST_CFG, prediction_tolerance=0.1, prediction_max_age=0.6)
    grid = OccupancyGrid(np.zeros((40, 80), np.int8), 0.1, name="hall")
    planner = RRTXReplanner(grid, goal=(7.3, 2.0), robot_radius=0.3, config=cfg)
    model = LinearHumanModel(speed="observed", noise="continuous")
    pose, t, kept = np.array([0.5, 2.0, 0.0]), 0.0, []
    for _ in range(12):
        people = crowd_turning(t)
        path = planner.update(pose, people, t)
        used = planner.space.people_cost
        kept.append(not path.stats["prediction_refreshed"])
        assert path.stats["prediction_age"] == pytest.approx(t - used.t0)
        assert t - used.t0 <= cfg.prediction_max_age + 1e-9
        assert used.people.ids.tolist() == people.ids.tolist()
        grid_t = np.linspace(t, used.t0 + cfg.prediction_horizon, 200)
        old = model.predict(used.people, times=np.clip(grid_t - used.t0, 0, 5.0)).means
        new = model.predict(people, times=np.clip(grid_t - t, 0, 5.0)).means
        assert np.max(np.linalg.norm(old - new, axis=-1)) <= cfg.prediction_tolerance + 1e-9
        t += 0.2
        pose = np.array([*(np.interp(t, path.times, path.positions[:, k]) for k in (0, 1)), 0.0])
    assert any(kept) and not all(kept[1:])
    tree = planner.tree
    base = edge_values(tree, "base")
    edges = [e for e in base if ROOT not in e]
    vu = np.array(edges)
    fresh, _ = tree.space.edge_costs(tree.X[vu[:, 0]], tree.X[vu[:, 1]])
    assert np.allclose([base[e] for e in edges], fresh, rtol=1e-12, atol=1e-12)
    check_tree(tree)
    check_bot(tree)


def test_people_cost_fades_past_the_horizon() -> None:
    """With ``fade``, past the horizon both integrands are weighted by the linear fade:
    against ``PredictedOccupancy`` times that weight (computed here), and ``reach_boxes``
    end where the influence does."""
    rng = np.random.default_rng(7)
    people = Pedestrians(np.arange(8), rng.uniform(0, 6, (8, 2)), rng.normal(0, 0.8, (8, 2)))
    pc = PeopleCost(people, t0=1.0, robot_radius=0.3, cost_dt=0.05, probability_floor=0.0,
                    fade=2.0)  # fmt: skip
    A = np.column_stack([rng.uniform(0, 6, (150, 2)), rng.uniform(4.0, 9.0, 150)])
    B = np.column_stack([A[:, :2] + rng.uniform(-1, 1, (150, 2)), A[:, 2] + 1.5])
    pred, prox = pc.integrals(A, B)
    seg, pts, ts, _ = pc.samples(A, B)
    k = np.bincount(seg)
    w = (B[seg, 2] - A[seg, 2]) / k[seg] * np.clip(1 - (ts - 1.0 - 5.0) / 2.0, 0, 1)
    occ = PredictedOccupancy(people, 0.3, t0=1.0, horizon=5.0)
    assert np.allclose(pred, np.bincount(seg, occ.at(pts, ts) * w), rtol=1e-9, atol=1e-12)
    assert (pred > 0).sum() > 10 and np.all(pred[A[:, 2] >= 8.0] == 0)
    assert np.all(prox[A[:, 2] >= 8.0] == 0)
    frozen = dataclasses.replace(pc, fade=np.inf).integrals(A, B)[0]
    assert np.all(pred <= frozen + 1e-15) and np.any(pred < frozen)
    boxes = pc.reach_boxes(1.0, 60.0, pad_xy=1.0, pad_t=0.5)
    assert max(hi[2] for _, hi in boxes) == pytest.approx(1.0 + 5.0 + 2.0 + 0.5)


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(events=events, seed=st.integers(0, 2**16))
def test_obstacles_block_exactly_the_edges_they_touch(events, seed) -> None:
    """After any events (moves included), an edge is blocked iff shapely finds its segment
    closer than obstacle radius + robot radius to some obstacle centre."""
    from shapely.geometry import LineString, Point

    tree = cached_tree(0.05)
    rng = np.random.default_rng(seed)
    for event in events:
        apply_event(tree, event, rng)
    discs = [(Point(*c), r + RADIUS) for c, r in tree.obstacles.values()]
    for (v, u), cost in edge_values(tree).items():
        line = LineString([tree.X[v], tree.X[u]])
        touching = any(line.distance(p) < r for p, r in discs)
        assert np.isinf(cost) == touching, (v, u)


@pytest.mark.slow
def test_static_quality_matches_ompl_rrtstar_at_equal_samples() -> None:
    """Issue 6: with nothing moving, RRTX's path length is within 2 % of OMPL RRT*'s at equal
    numbers of samples (median over seeds; 20 x 8 m hall with two offset walls, both planners
    with a 1.5 m range). ``benchmarks/rrtx_replanning.py`` part 3 runs more seeds and sizes."""
    from crowdplan.planners.rrtstar import OMPLPlannerConfig, RRTstarPlanner

    data = np.zeros((80, 200), np.int8)
    data[0:55, 70:72] = 100
    data[25:80, 130:132] = 100
    grid = OccupancyGrid(data, 0.1, name="hall walls")
    ratios = []
    for seed in range(3):
        problem = Problem(
            grid, (1.0, 4.0), (19.0, 4.0), robot_radius=0.35, max_iterations=1000, seed=seed
        )
        rx = RRTXPlanner(RRTXConfig(delta=1.5, max_nodes=10_000)).plan(problem)
        rs = RRTstarPlanner(OMPLPlannerConfig(range=1.5)).plan(problem)
        assert path_is_collision_free(grid, rx.positions, 0.35)
        ratios.append(rx.cost.length / rs.cost.length)
    assert np.median(ratios) <= 1.02


def test_pose_within_the_planning_margin_of_a_wall_snaps_out() -> None:
    """Closed-loop failure: the chair (disc 0.4 m) came within the planning radius (0.6 m) of
    the corridor's wall without touching it, and every update was invalid for ever. Rule
    (module notes, "A pose near a wall"): plan from the nearest free position within
    ``start_snap``; the path starts at the pose, and the rest is free for the planning radius."""
    from crowdplan.humans.scenarios import corridor_head_on
    from crowdplan.navigation import RRTX_PLAN_SPEED
    from crowdplan.robots import RobotGeometry

    grid = corridor_head_on(1, seed=0).grid
    radius = RobotGeometry().planning_radius
    cfg = RRTXConfig(
        space="xyt",
        seed=0,
        v_max=RRTX_PLAN_SPEED,
        initial_samples=300,
        samples_per_update=10,
        max_nodes=800,
        time_horizon=40.0,
    )
    pose = (-6.44, 0.37, 0.0)
    assert not grid.is_free([pose[:2]], radius)[0]  # in the margin, not in the wall
    path = RRTXReplanner(grid, (5.5, 0.0), radius, cfg).update(pose, None, 0.0)
    assert path.valid
    assert path.positions[0].tolist() == [-6.44, 0.37] and path.times[0] == 0.0
    hop = float(np.hypot(*(path.positions[1] - path.positions[0])))
    assert 0 < hop <= cfg.start_snap and path.stats["start_snap"] == pytest.approx(hop)
    assert path.times[1] == pytest.approx(hop / cfg.v_max)
    assert path.positions[-1].tolist() == [5.5, 0.0]
    assert np.all(np.diff(path.times) > 0)
    assert path_is_collision_free(grid, path.positions[1:], radius)
    # Without the rule the same pose is not valid (the closed-loop failure).
    off = dataclasses.replace(cfg, start_snap=0.0)
    assert not RRTXReplanner(grid, (5.5, 0.0), radius, off).update(pose, None, 0.0).valid


def test_standing_people_spread_is_capped_and_walkers_keep_the_model() -> None:
    """``standing_max_std``: a standing person's isotropic variance is
    ``min(q tau^3 / 3 + (sigma_speed tau)^2, cap^2) + floor`` (scipy's non-central
    chi-square per sample, as an independent oracle); walkers' integrals are unchanged."""
    from scipy.stats import ncx2

    rng = np.random.default_rng(7)
    n = 6
    standing = Pedestrians(
        np.arange(n), rng.uniform(0, 6, (n, 2)), rng.uniform(-0.1, 0.1, (n, 2)), radii=0.3
    )
    model = LinearHumanModel(speed="observed", noise="continuous")
    kw = dict(t0=1.0, robot_radius=0.3, cost_dt=0.05, probability_floor=0.0, model=model)
    capped = PeopleCost(standing, standing_max_std=0.4, **kw)
    A = np.column_stack([rng.uniform(0, 6, (120, 2)), rng.uniform(1.0, 8.0, 120)])
    B = np.column_stack(
        [A[:, :2] + rng.uniform(-1, 1, (120, 2)), A[:, 2] + rng.uniform(0.5, 3.0, 120)]
    )
    pred, _ = capped.integrals(A, B)
    seg, pts, ts, w = capped.samples(A, B)
    tau = np.clip(ts - 1.0, 0.0, 5.0)
    var = np.minimum(model.lateral_variance(tau) + (model.sigma_speed * tau) ** 2, 0.4**2)
    var = var + model.min_std**2
    free = np.ones(len(ts))
    for i in range(n):
        mean = standing.positions[i] + tau[:, None] * standing.velocities[i]
        d2 = np.sum((pts - mean) ** 2, axis=1)
        free *= 1.0 - ncx2.cdf(0.6**2 / var, 2.0, d2 / var)
    expected = np.bincount(seg, (1.0 - free) * w, minlength=len(A))
    assert np.allclose(pred, expected, rtol=1e-7, atol=1e-10)
    assert (pred > 0).sum() > 20
    uncapped, _ = PeopleCost(standing, **kw).integrals(A, B)
    assert not np.allclose(uncapped, pred)
    walkers = Pedestrians(np.arange(n), standing.positions, rng.normal(0, 0.8, (n, 2)) + 0.5)
    assert np.array_equal(
        PeopleCost(walkers, standing_max_std=0.4, **kw).integrals(A, B)[0],
        PeopleCost(walkers, **kw).integrals(A, B)[0],
    )
    with pytest.raises(InvalidArgument, match="standing_max_std"):
        RRTXConfig(standing_max_std=0.0)


def test_straight_line_seed_gives_a_top_speed_path_on_a_sparse_tree() -> None:
    """``seed_straight``: on a sparse tree the seeded chain gives the top-speed line (arrival
    at the first goal node after it), and the tree stays consistent (Dijkstra) and
    admissible."""
    cfg = RRTXConfig(
        space="xyt", initial_samples=40, samples_per_update=0, time_horizon=30.0, seed_straight=True
    )
    goal, pose = (7.5, 0.5), (0.5, 0.5, 0.0)
    grid = OccupancyGrid(np.zeros((10, 80), np.int8), 0.1)
    seeded = RRTXReplanner(grid, goal, 0.3, cfg)
    b = seeded.update(pose, None, 0.0)
    assert b.valid and b.stats["seeded"] > 0
    assert b.times[-1] <= np.ceil(7.0 / cfg.v_max) + 1e-9
    tree = seeded.tree
    check_tree(tree)
    hops = len(tree.tree_path(tree.v_bot))
    d = dijkstra_cost_to_goal(tree)[tree.v_bot]
    assert abs(tree.g[tree.v_bot] - d) <= cfg.epsilon * hops + 1e-9
    v, u, _ = tree.graph_edges()
    keep = u != ROOT
    assert tree.space.admissible(tree.X[v[keep]], tree.X[u[keep]]).all()


def test_people_max_std_caps_every_persons_spread() -> None:
    """``max_std``: each person's variance per axis (heading, normal) is
    ``min(model's, cap^2) + floor``, checked against the library's disc integral with
    the capped covariance built here; a standing person's isotropic one likewise."""
    from crowdplan.humans.occupancy import disc_overlap_probability

    rng = np.random.default_rng(11)
    n = 6
    vel = rng.normal(0, 0.8, (n, 2))
    vel[0] = 0.0  # one standing person
    people = Pedestrians(np.arange(n), rng.uniform(0, 6, (n, 2)), vel, radii=0.3)
    model = LinearHumanModel(speed="observed", noise="continuous")
    kw = dict(t0=1.0, robot_radius=0.3, cost_dt=0.05, probability_floor=0.0, model=model)
    capped = PeopleCost(people, max_std=0.5, **kw)
    A = np.column_stack([rng.uniform(0, 6, (120, 2)), rng.uniform(1.0, 9.0, 120)])
    B = np.column_stack(
        [A[:, :2] + rng.uniform(-1, 1, (120, 2)), A[:, 2] + rng.uniform(0.5, 3.0, 120)]
    )
    pred, _ = capped.integrals(A, B)
    seg, pts, ts, w = capped.samples(A, B)
    tau = np.clip(ts - 1.0, 0.0, 5.0)
    speeds = np.hypot(*vel.T)
    e = np.where(speeds[:, None] > 0, vel / np.where(speeds > 0, speeds, 1)[:, None], [1, 0])
    nrm = np.column_stack([-e[:, 1], e[:, 0]])
    lat = model.lateral_variance(tau)
    lon = (model.sigma_speed * tau) ** 2
    free = np.ones(len(ts))
    for i in range(n):
        if speeds[i] > 0:
            v_e, v_n = np.minimum(lon, 0.25), np.minimum(lat, 0.25)
        else:
            v_e = v_n = np.minimum(lat + lon, 0.25)
        v_e, v_n = v_e + model.min_std**2, v_n + model.min_std**2
        cov = v_e[:, None, None] * np.outer(e[i], e[i]) + v_n[:, None, None] * np.outer(
            nrm[i], nrm[i]
        )
        mean = people.positions[i] + tau[:, None] * vel[i]
        free *= 1.0 - disc_overlap_probability(mean, cov, pts, 0.6)
    expected = np.bincount(seg, (1.0 - free) * w, minlength=len(A))
    assert np.allclose(pred, expected, rtol=1e-7, atol=1e-10)
    assert (pred > 0).sum() > 20
    assert not np.allclose(PeopleCost(people, **kw).integrals(A, B)[0], pred)
    with pytest.raises(InvalidArgument, match="max_std"):
        PeopleCost(people, max_std=0.0, **kw)
    with pytest.raises(InvalidArgument, match="people_max_std"):
        RRTXConfig(people_max_std=-1.0)


@pytest.mark.parametrize("fade", [1.0, np.inf])
def test_waiting_past_the_horizon_pays_only_while_the_people_cost_fades(fade) -> None:
    """The rule that ended the postponement (module notes, "People beyond the prediction
    horizon"): with the frozen prediction at full weight and a capped spread, an edge
    past the horizon costs the same whenever it is driven, so putting a meeting off
    beyond the horizon (a wait) buys nothing; with the former 1 s fade it became free."""
    people = Pedestrians([1, 2], [[4.0, 2.0], [6.0, 1.0]], [[-0.6, 0.0], [0.0, 0.0]], radii=0.3)
    pc = PeopleCost(people, 0.0, 0.35, cost_dt=0.1, fade=fade, max_std=0.5)
    A = np.array([[1.0, 2.0, 0.0], [3.0, 1.5, 0.0], [5.0, 1.0, 0.0]])
    B = A + np.array([2.0, 0.0, 5.0])
    shift = [np.array([0.0, 0.0, s]) for s in (6.0, 9.0, 20.0)]
    late = [np.array(pc.integrals(A + d, B + d)) for d in shift]
    if np.isinf(fade):
        assert late[0][0][[0, 2]].min() > 0.05  # both people still matter past the horizon
        assert all(np.array_equal(late[0], x) for x in late[1:])
    else:
        assert all(np.all(x == 0) for x in late)


def _hall_replanner(**options) -> RRTXReplanner:
    cfg = RRTXConfig(space="xyt", initial_samples=300, samples_per_update=20,
                     time_horizon=30.0, seed=1, **options)  # fmt: skip
    return RRTXReplanner(OccupancyGrid(np.zeros((40, 80), np.int8), 0.1), (7.3, 2.0), 0.3, cfg)


def _same_tree_paths(people, a: RRTXReplanner, b: RRTXReplanner):
    """Two updates of two replanners from one pose; their trees must be the same (the
    options compared only change the returned path).  Returns both last paths, and
    both as ``(x, y, t)`` rows."""
    for t in (0.0, 0.2):
        pa = a.update((0.5, 2.0, 0.0), people, t)
        pb = b.update((0.5, 2.0, 0.0), people, t)
    assert np.array_equal(a.tree.X[: a.tree.n], b.tree.X[: b.tree.n], True)
    rows = [np.column_stack([q.positions, q.times]) for q in (pa, pb)]
    return pa, pb, rows[0], rows[1]


def test_joined_path_is_a_cheaper_suffix_of_the_tree_path() -> None:
    """``join_path``: the same tree (the option does not touch it), a path from the pose
    to a node of the tree path and on along it, costing no more than the tree path;
    with nobody near the start the candidates tie and the farthest is taken."""
    people = Pedestrians([1], [[6.0, 0.5]], [[0.0, 0.5]])
    plain, joined = _hall_replanner(), _hall_replanner(join_path=True)
    *_, A, B = _same_tree_paths(people, plain, joined)
    assert np.array_equal(B[0], A[0]) and np.array_equal(B[1:], A[len(A) - len(B) + 1 :])
    assert len(B) < len(A)  # this case joins past the first node
    hops = len(A) - 1
    assert joined.path_cost(B) <= plain.path_cost(A) + plain.cfg.epsilon * hops + 1e-9


def test_commitment_keeps_the_retimed_previous_path_unless_much_cheaper() -> None:
    """``commit_margin``: a chair left 1 s behind its schedule gets the previous path,
    delayed as a whole so that its first leg is at top speed, unless the tree's path is
    cheaper by more than the margin; the reported costs are the paths' exact costs."""
    planner = _hall_replanner(commit_margin=1.0, join_path=True)
    first = planner.update((0.5, 2.0, 0.0), None, 0.0)
    prev = np.column_stack([first.positions, first.times])
    second = planner.update((0.5, 2.0, 0.0), None, 1.0)  # the chair did not move
    s = second.stats
    assert s["committed"] and s["new_cost"] >= s["previous_cost"] - 1.0
    rest = prev[prev[:, 2] > 1.0]
    assert np.array_equal(second.positions[1:], rest[:, :2])
    delay = second.times[1:] - rest[:, 2]
    assert np.allclose(delay, delay[0], atol=1e-9) and delay[0] > 0
    leg = np.hypot(*(second.positions[1] - second.positions[0]))
    assert leg / (second.times[1] - second.times[0]) == pytest.approx(planner.cfg.v_max)
    states = np.column_stack([second.positions, second.times])
    assert s["previous_cost"] == pytest.approx(planner.path_cost(states), rel=1e-12)
    # Without commitment the same tree's path is returned, and no comparison is made.
    free = _hall_replanner(join_path=True)
    free.update((0.5, 2.0, 0.0), None, 0.0)
    assert "committed" not in free.update((0.5, 2.0, 0.0), None, 1.0).stats
    with pytest.raises(InvalidArgument, match="commit_margin"):
        RRTXConfig(commit_margin=-1.0)


def test_cone_samples_lie_on_the_lower_face_of_the_robots_cone() -> None:
    """``cone_bias``: a cone sample at distance ``d`` from the robot is timed between
    ``d / v_max`` and ``(1 + cone_slack) d / v_max`` after the robot, and can still reach
    the goal inside the window and within the best known cost; the tree grown from them
    (``cone_bias=1``: every sample is one) stays exact."""
    cfg = dataclasses.replace(ST_CFG, space="xyt", cone_bias=1.0, cone_slack=0.3)
    planner = RRTXReplanner(OccupancyGrid(np.zeros((40, 80), np.int8), 0.1), (7.3, 2.0), 0.3, cfg)
    planner.update((1.0, 2.0, 0.0), None, 2.0)
    tree, sp = planner.tree, planner.space
    robot, drawn = tree.robot.copy(), []
    for _ in range(1000):
        x = tree.sample_cone()
        if x is not None:
            drawn.append(x)
    X = np.array(drawn)
    assert len(X) > 50
    travel = np.hypot(*(X[:, :2] - robot[:2]).T) / cfg.v_max
    lag = X[:, 2] - robot[2]
    assert np.all(lag >= travel - 1e-12) and np.all(lag <= 1.3 * travel + 1e-12)
    latest = min(sp.t_max, sp.t_now + sp.cost_bound)
    assert np.isfinite(sp.cost_bound)
    assert np.all(X[:, 2] + np.hypot(*(X[:, :2] - sp.goal_xy).T) / cfg.v_max < latest)
    assert np.max(lag / travel) > 1.25 and np.min(lag / travel) < 1.05  # the slack is used
    check_tree(tree)
    check_bot(tree)
    for name, bad in (("cone_bias", 1.5), ("cone_slack", -0.1), ("cone_prune", -1.0)):
        with pytest.raises(InvalidArgument, match=name):
            RRTXConfig(**{name: bad})


def test_pruning_outside_the_robots_cone_keeps_every_path_from_the_robot() -> None:
    """``cone_prune``: the nodes the robot cannot reach at ``v_max`` (by more than the
    margin) go, the goal nodes stay; every kept node keeps its out-edges, parent and cost
    (a node reachable from the robot only leads to reachable ones), so the robot's path
    and cost are unchanged and the tree still matches Dijkstra."""
    planner, _ = run_replanner(steps=4)
    tree, plain = copy.deepcopy(planner.tree), copy.deepcopy(planner.tree)
    pose = tree.robot + np.array([0.0, 0.0, 2.0])  # the chair stood still for 2 s: late
    margin = 0.5
    live = np.flatnonzero(tree.alive[: tree.n])
    live = live[(live != ROOT) & (tree.parent[live] != ROOT)]
    gap = np.hypot(*(tree.X[live, :2] - pose[:2]).T) - ST_CFG.v_max * (tree.X[live, 2] - pose[2])
    assert (gap > margin).sum() > 20  # the test has something to prune
    kept = live[gap <= margin]
    plain.set_robot(pose)
    b = plain.v_bot
    out_before = {int(v): set(tree.out(v)) for v in kept}
    parent_before = tree.parent[kept].copy()
    removed = tree.prune_unreachable(pose, margin)
    assert removed == (gap > margin).sum()
    assert tree.alive[kept].all() and not tree.alive[live[gap > margin]].any()
    assert all(set(tree.out(v)) == out_before[int(v)] for v in kept)
    assert np.array_equal(tree.parent[kept], parent_before)
    tree.set_robot(pose)
    assert b >= 0 and tree.v_bot == b and tree.lmc[b] == plain.lmc[b]
    assert tree.tree_path(b) == plain.tree_path(b)
    check_tree(tree)
    check_bot(tree)


def test_committed_path_is_joined_past_a_state_the_chair_has_passed() -> None:
    """``commit_margin`` with ``join_path``: the kept previous path is joined like the
    tree's (the farthest state a direct motion reaches at the least cost), so a chair
    that drove past a state beside its route is not sent back to it; the join costs no
    more than the re-timed path it shortens. Without the join the state stays first."""
    previous = np.array([[0.5, 2.0, 0.0], [1.0, 2.3, 1.5], [7.3, 2.0, 13.5]])
    pose = (1.2, 2.0, 0.0)  # at t = 1: past (1.0, 2.3), which is behind it on the left
    out = {}
    for join in (True, False):
        planner = _hall_replanner(commit_margin=1.0, join_path=join)
        planner.update((0.5, 2.0, 0.0), None, 0.0)
        planner._committed = previous.copy()
        out[join] = (planner, planner.update(pose, None, 1.0))
    planner, joined = out[True]
    _, plain = out[False]
    assert joined.stats["committed"] and plain.stats["committed"]
    retimed = np.column_stack([plain.positions, plain.times])
    assert retimed[1, :2].tolist() == [1.0, 2.3]  # the passed state comes first without
    assert joined.positions.tolist() == [[1.2, 2.0], [7.3, 2.0]]
    assert joined.times[-1] == pytest.approx(retimed[-1, 2])  # same arrival, no detour back
    states = np.column_stack([joined.positions, joined.times])
    assert planner.path_cost(states) <= planner.path_cost(retimed) + 1e-9
    assert joined.stats["previous_cost"] == pytest.approx(planner.path_cost(states), rel=1e-12)


def test_retimed_route_is_returned_when_it_is_cheaper() -> None:
    """``retime_speeds``: on a sparse tree the tree's path dawdles; the same route driven at
    top speed from the pose is offered beside it and returned because it costs less (the
    same tree: the option does not touch it); its legs are admissible and free, it drops
    no corner of the route."""
    people = Pedestrians([1], [[6.0, 0.5]], [[0.0, 0.5]])
    plain, fast = (
        _hall_replanner(join_path=True),
        _hall_replanner(join_path=True, retime_speeds=(1.0, 0.8)),
    )
    _, b, A, B = _same_tree_paths(people, plain, fast)
    assert b.stats["new_retimed"] in (1.0, 0.8)
    assert fast.path_cost(B) < plain.path_cost(A) - 0.5
    moving = np.concatenate([[True], np.hypot(*np.diff(A[:, :2], axis=0).T) > 1e-9])
    assert np.array_equal(B[:, :2], A[moving, :2])  # the same route
    speed = np.hypot(*np.diff(B[:, :2], axis=0).T) / np.diff(B[:, 2])
    assert np.allclose(speed, b.stats["new_retimed"] * fast.cfg.v_max, rtol=1e-6)
    assert fast.space.admissible(B[:-1], B[1:]).all()
    with pytest.raises(InvalidArgument, match="retime_speeds"):
        RRTXConfig(retime_speeds=(1.5,))


def test_join_pays_the_turn_from_the_chairs_heading() -> None:
    """``join_turn_rate``: a candidate of the join pays ``|heading error| / rate``; a chair
    facing west joins the state ahead of it (west) rather than the tied farthest one
    behind it, which it joins without the rate (or without a heading)."""
    states = np.array([[1.2, 2.0, 1.0], [0.9, 2.0, 2.0], [7.3, 2.0, 14.0]])
    chosen = {}
    for rate in (None, 0.5):
        planner = _hall_replanner(join_path=True, join_turn_rate=rate)
        planner.update((1.2, 2.0, math.pi), None, 1.0)  # facing west
        chosen[rate] = planner.join_states(states)
        if rate is not None:
            turn = planner.turn_time(states[0], states[1:])
            assert turn == pytest.approx([0.0, math.pi / 0.5])
    assert chosen[None].tolist() == states[[0, 2]].tolist()  # tie: the farthest
    assert chosen[0.5].tolist() == states.tolist()  # the turn to face east costs 6.3 s
    with pytest.raises(InvalidArgument, match="join_turn_rate"):
        RRTXConfig(join_turn_rate=0.0)
