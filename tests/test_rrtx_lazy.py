"""The lazy refresh of RRTX's people costs (``crowdplan.planners.rrtx.lazy``).

References: the eager refresh (every edge costed by ``SpaceTimeSpace.edge_costs``) on the
same runs, scipy's Dijkstra on the graph the tree holds (``tests/test_rrtx.py``'s
oracle), and ``edge_costs`` itself for the compiled one-edge evaluator.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from crowdplan.costmaps.people_cost import PeopleCost
from crowdplan.costmaps.people_kernel import QUAD, scratch
from crowdplan.humans import LinearHumanModel, Pedestrians
from crowdplan.maps.grid import OccupancyGrid
from crowdplan.planners.rrtx import ROOT, RRTXConfig, RRTXReplanner, SpaceTimeSpace
from crowdplan.planners.rrtx import lazy as rrtx_lazy
from crowdplan.planners.rrtx.lazy import _edge_cost, lazy_shortest_paths
from tests.test_rrtx import check_every_node, check_tree, drain

HALL = OccupancyGrid(np.zeros((40, 80), np.int8), 0.1, name="hall")
GOAL = (7.3, 2.0)
CFG = RRTXConfig(
    epsilon=0.0,
    prediction_tolerance=0.0,  # a fresh prediction, and so a refresh, at every call
    recompute_fraction=0.0,  # every refresh lazy (the eager runs: lazy_refresh=False)
    delta=1.2,
    time_horizon=25.0,
    initial_samples=500,
    samples_per_update=40,
    seed=3,
)


def walkers(t: float) -> Pedestrians:
    """Three people on straight lines; their true state at time t."""
    p0 = np.array([[3.0, 0.3], [6.0, 2.0], [4.5, 3.8]])
    v = np.array([[0.0, 0.9], [-0.8, 0.0], [0.3, -0.7]])
    return Pedestrians([1, 2, 3], p0 + t * v, v)


def with_standing(t: float) -> Pedestrians:
    """The walkers and two people standing near the straight line to the goal (isotropic
    spreads: the compiled evaluator hands their edges back to Python)."""
    w = walkers(t)
    pos = np.vstack([w.positions, [[2.5, 2.3], [5.0, 1.6]]])
    vel = np.vstack([w.velocities, np.zeros((2, 2))])
    return Pedestrians([1, 2, 3, 4, 5], pos, vel)


def run(cfg: RRTXConfig, people=walkers, steps: int = 6, check=None):
    """The replanner at 5 Hz along its own paths; per update ``(path cost, live nodes, their
    g, their parents)``; ``check(planner)`` after each update."""
    planner = RRTXReplanner(HALL, goal=GOAL, robot_radius=0.3, config=cfg)
    pose, t, out = np.array([0.5, 2.0, 0.0]), 0.0, []
    for _ in range(steps):
        path = planner.update(pose, people(t), t)
        tree = planner.tree
        live = np.flatnonzero(tree.alive[: tree.n])
        out.append((path.cost, live, tree.g[live].copy(), tree.parent[live].copy()))
        if check is not None:
            check(planner)
        t += 1.0 / cfg.replan_rate
        pose = np.array([*(np.interp(t, path.times, path.positions[:, i]) for i in (0, 1)), 0])
    return planner, out


def no_pending_parent_edge(planner: RRTXReplanner) -> None:
    """Read before anything costs the pending edges: every parent edge is exact."""
    tree = planner.tree
    kids = np.flatnonzero(tree.alive[: tree.n] & (tree.parent[: tree.n] >= 0))
    rows = np.array([tree.row(v, int(tree.parent[v])) for v in kids])
    assert np.all(rows >= 0)
    assert not tree.edges.pending[rows].any()


@pytest.mark.parametrize("people", [walkers, with_standing], ids=["walkers", "standing"])
def test_lazy_refresh_plans_what_the_eager_one_plans(people) -> None:
    """The same runs with every edge costed (eager) and lazily: the same nodes, the same
    cost-to-goal and parent of every node and the same path cost at every update, to the
    bit."""
    _, eager = run(dataclasses.replace(CFG, lazy_refresh=False), people)
    lazy_planner, lazy = run(CFG, people, check=no_pending_parent_edge)
    counters = lazy_planner.tree.counters
    assert counters.edges_deferred > 0
    for (c_e, live_e, g_e, p_e), (c_l, live_l, g_l, p_l) in zip(eager, lazy, strict=True):
        assert np.array_equal(live_e, live_l)
        # The same edge costs to the bit (one kernel, one sum), so the same minima; ties
        # go to the smallest id in both searches, so the same parents.
        assert np.array_equal(g_l, g_e)
        assert np.array_equal(p_l, p_e)
        assert c_l == c_e


def test_lazy_refresh_costs_fewer_edges_and_stays_exact() -> None:
    """After the lazy runs: fewer edges costed than deferred; every pending edge held a lower
    bound of its cost; once the queue is drained, every node's g is scipy's Dijkstra on the
    exact costs (``graph_edges`` costs the pending edges first)."""
    planner, _ = run(CFG, check=no_pending_parent_edge)
    tree = planner.tree
    E = tree.edges
    c = tree.counters
    assert 0 < c.edges_recomputed < c.edges_deferred
    pending = np.flatnonzero(E.pending[: E.m] & E.live[: E.m])
    assert len(pending) > 0
    bounds = E.base[pending].copy()
    check_tree(tree)
    drain(tree)
    check_every_node(tree)  # costs every pending edge through graph_edges
    assert not E.pending[: E.m].any()
    assert np.all(E.base[pending] >= bounds)
    assert np.any(E.base[pending] > bounds)  # people did cost something there


def test_edges_python_must_finish_pause_and_resume_the_search() -> None:
    """With no room for integration pieces (``max_dt=0``) the compiled evaluator hands every
    edge of more than two pieces back to Python: the search still gives the eager one's
    costs-to-goal."""
    planner, _ = run(dataclasses.replace(CFG, lazy_refresh=False), steps=2)
    tree = planner.tree
    E = tree.edges
    rows = E.live_rows()
    rows = rows[(E.v[rows] != ROOT) & (E.u[rows] != ROOT)]
    exact = E.base[rows].copy()
    want, _ = E.shortest_paths(tree.n, ROOT)
    E.defer(rows, tree.space.cost_lower_bound(tree.X[E.v[rows]], tree.X[E.u[rows]]))
    calls = []
    costs = tree.space.edge_costs
    tree.space.edge_costs = lambda A, B: calls.append(len(A)) or costs(A, B)
    dist, _, costed = lazy_shortest_paths(E, tree.n, ROOT, tree.X, tree.space, max_dt=0.0)
    assert calls and set(calls) == {1} and len(calls) <= costed
    assert np.array_equal(dist, want)
    done = ~E.pending[rows]
    assert np.array_equal(E.base[rows][done], exact[done])


def test_compiled_one_edge_cost_is_edge_costs() -> None:
    """``_edge_cost`` against ``SpaceTimeSpace.edge_costs`` on random edges among walkers and
    a standing person: the same value, to the bit, and the same "people involved" flag;
    with a 1 cm spread floor, the standing person's pairs just after the observation are
    beyond the isotropic series' range and their edges are handed back to Python."""
    rng = np.random.default_rng(0)
    people = Pedestrians(
        [1, 2, 3, 4], rng.uniform(0, 4, (4, 2)), [[0.8, 0.1], [-0.5, 0.4], [0.0, -1.0], [0, 0]]
    )
    pc = PeopleCost(people, t0=0.0, robot_radius=0.3, max_std=0.5)
    sharp = dataclasses.replace(pc, model=LinearHumanModel(noise="continuous", min_std=0.01))
    space = SpaceTimeSpace(HALL, robot_radius=0.3, v_max=0.5, people_cost=pc)
    A = np.column_stack([rng.uniform(0, 4, (200, 2)), rng.uniform(0, 8, 200)])
    B = A + np.column_stack([rng.uniform(-0.4, 0.4, (200, 2)), rng.uniform(0.8, 3.0, 200)])
    near = people.positions[3] + rng.normal(0, 0.1, (20, 2))  # past the standing person
    A = np.vstack([A, np.column_stack([near, np.zeros(20)])])
    B = np.vstack([B, np.column_stack([near + np.array([0.2, 0.0]), np.full(20, 0.5)])])
    for cost_model, handed_back in ((pc, False), (sharp, True)):
        space.people_cost = cost_model
        want, want_sens = space.edge_costs(A, B)
        P, par = cost_model.kernel_args()
        work, cache = scratch(P.shape[0], par, QUAD)
        buf = np.zeros((3, 64))
        got = [
            _edge_cost(a, b, P, par, QUAD, pc.cost_dt, space.prediction_weight,
                       space.proxemic_weight, buf, work, cache)
            for a, b in zip(A, B)
        ]  # fmt: skip
        ok = np.array([g[2] for g in got])
        assert ok[:200].all()
        assert (not ok.all()) == handed_back
        cost = np.array([g[0] for g in got])
        sens = np.array([g[1] for g in got])
        assert np.array_equal(cost[ok], want[ok])  # the same sums: the same bits
        assert np.array_equal(sens[ok], want_sens[ok])
        assert want_sens[ok].any()


def test_lazy_module_is_used_by_the_recompute(monkeypatch) -> None:
    """The closed-loop rules (``recompute_fraction`` set) go through the lazy search; with
    ``lazy_refresh=False`` it is never called."""
    calls = []
    search = rrtx_lazy.lazy_shortest_paths
    monkeypatch.setattr(
        "crowdplan.planners.rrtx.repair.lazy_shortest_paths",
        lambda *a, **k: calls.append(1) or search(*a, **k),
    )
    run(dataclasses.replace(CFG, lazy_refresh=False), steps=3)
    assert calls == []
    run(CFG, steps=3)
    assert len(calls) >= 2


def _fresh_cost(tree, v: int, u: int) -> float:
    return float(tree.space.edge_costs(tree.X[[v]], tree.X[[u]])[0][0])


def _hide_exact_best(tree, v: int) -> bool:
    """Mark as orphans the out-neighbours of ``v`` whose exact edges beat its best pending one
    by the stored values, so that a bound wins ``updateLMC``'s comparison; False if ``v``
    has no pending out-edge."""
    outs = [(u, row) for u, row in (*tree.out0[v].items(), *tree.outr[v].items())
            if not tree.orphan[u] and tree.parent[u] != v]  # fmt: skip
    E = tree.edges
    pending = [E.cost[row] + tree.lmc[u] for u, row in outs if E.pending[row]]
    if not pending or not np.isfinite(min(pending)):
        return False
    for u, row in outs:
        if not E.pending[row] and E.cost[row] + tree.lmc[u] <= min(pending):
            tree.orphan[u] = True
    return True


def test_node_by_node_steps_cost_a_pending_edge_before_taking_it() -> None:
    """``updateLMC`` and ``rewireNeighbors`` after a lazy refresh: a node that takes a parent
    through a pending edge gets the edge's exact cost (``edge_costs``), never its bound."""
    planner, _ = run(CFG, steps=3)
    tree = planner.tree
    E = tree.edges
    r = tree.radius()
    pend = np.flatnonzero(E.pending[: E.m] & E.live[: E.m])
    # updateLMC: a node whose best out-edge by the stored values (bounds where pending) is
    # pending (its better exact ones hidden as orphans), as if it had lost its path.
    v = next(x for x in map(int, E.v[pend]) if x != ROOT and _hide_exact_best(tree, x))
    tree.lmc[v] = np.inf
    tree.update_lmc(v, r)
    p = int(tree.parent[v])
    assert not E.pending[tree.row(v, p)]
    assert tree.lmc[v] == _fresh_cost(tree, v, p) + tree.lmc[p]
    outs = [(u, row) for u, row in tree.out0[v].items()] + list(tree.outr[v].items())
    exact = [_fresh_cost(tree, v, u) + tree.lmc[u] for u, _ in outs if not tree.orphan[u]
             and tree.parent[u] != v]  # fmt: skip
    assert tree.lmc[v] == pytest.approx(min(exact), rel=1e-12)
    # rewireNeighbors: every in-neighbour is offered v (their lmc as if lost).
    pend = np.flatnonzero(E.pending[: E.m] & E.live[: E.m])  # updateLMC costed some
    w = int(next(x for x in E.u[pend] if x != ROOT and tree.g[x] < np.inf))
    ins = [u for u in (*tree.in0[w], *tree.inr[w]) if u != tree.parent[w]]
    assert any(E.pending[tree.row(u, w)] for u in ins)
    tree.g[w] = np.inf  # so that w offers itself
    for u in ins:
        tree.lmc[u] = np.inf
    tree.rewire_neighbors(w, r)
    took = [u for u in ins if tree.parent[u] == w]
    assert took
    for u in took:
        assert not E.pending[tree.row(u, w)]
        assert tree.lmc[u] == pytest.approx(_fresh_cost(tree, u, w) + tree.lmc[w], rel=1e-12)
