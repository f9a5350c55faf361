"""RRTX's edge table: the grid's disc queries against a brute-force numpy check, row reuse,
the subtree mask against a walk over children, the shortest paths and their partial
repair against scipy's."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from crowdplan.planners.rrtx.graph import EdgeTable, segments_hit, subtree_mask


def distance(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Distance from point ``c`` to each segment ``a[i] -> b[i]``, plain numpy."""
    ab = b - a
    L2 = np.sum(ab * ab, axis=1)
    s = np.clip(np.sum((c - a) * ab, axis=1) / np.where(L2 > 0, L2, 1.0), 0.0, 1.0)
    closest = a + s[:, None] * ab
    return np.hypot(closest[:, 0] - c[0], closest[:, 1] - c[1])


def hits(table: EdgeTable, centres: np.ndarray, reach: np.ndarray, sign: int, counts) -> None:
    """Discs appearing (sign 1) or vanishing (-1), through the table's one-pass query."""
    none = np.full(len(reach), -1.0)
    if sign > 0:
        move(table, centres, none, centres, reach, counts)
    else:
        move(table, centres, reach, centres, none, counts)


def move(table: EdgeTable, old, old_reach, new, new_reach, counts: np.ndarray) -> None:
    """``counts += `` the table's changes, which name each row once, ascending, nonzero."""
    rows, change = table.disc_changes(old, old_reach, new, new_reach)
    assert np.all(np.diff(rows) > 0) and np.all(change != 0)
    counts[rows] += change


def touching(table: EdgeTable, centres: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """Per row: how many discs the plain numpy distance puts within reach."""
    counts = np.zeros(table.m, np.int64)
    rows = table.live_rows()
    a, b = table.ends[rows, :2], table.ends[rows, 2:]
    for c, r in zip(centres, reach):
        counts[rows] += distance(a, b, c) < r
    return counts


def random_edges(rng: np.random.Generator, k: int, size: float = 20.0, step: float = 1.5):
    a = rng.uniform(0.0, size, (k, 2))
    b = a + rng.uniform(-step, step, (k, 2))
    v = 2 * rng.choice(10**7, k, replace=False)  # node pairs (v, v + 1), most unique
    return v, v + 1, rng.uniform(0.1, 2.0, k), a, b


def add(table: EdgeTable, rng: np.random.Generator, k: int, twins: float = 0.0, **kw) -> np.ndarray:
    """``k`` random edges, and the reverse edge (the same segment) of a share ``twins``
    of them, as the plane's trees have: their rows share one grid entry."""
    v, u, cost, a, b = random_edges(rng, k, **kw)
    rows = table.add(v, u, cost, cost, np.zeros(k, bool), a, b)
    back = rng.random(k) < twins
    if back.any():
        rows = np.r_[rows, table.add(u[back], v[back], cost[back], cost[back],
                                     np.zeros(back.sum(), bool), b[back], a[back])]  # fmt: skip
    return rows


@pytest.mark.parametrize("seed", range(4))
def test_disc_queries_match_a_brute_force_check_through_growth_drops_and_reuse(seed) -> None:
    rng = np.random.default_rng(seed)
    table = EdgeTable(capacity=16)
    add(table, rng, 3000, twins=0.7)
    nan_rows = table.add([7], [0], [0.0], [0.0], [False], np.full((1, 2), np.nan), np.zeros((1, 2)))
    for step in range(6):
        centres = rng.uniform(-1.0, 21.0, (12, 2))
        reach = rng.uniform(0.1, 1.2, 12)
        counts = np.zeros(table.m, np.int64)
        hits(table, centres, reach, 1, counts)
        expected = touching(table, centres, reach)
        assert np.array_equal(counts, expected)
        assert expected.sum() > 0
        # An edge and its reverse are one grid entry, tested once (most, before the drops).
        entries = sum(len(grid[0]) for grid in table._grids)
        assert entries < (0.65 if step == 0 else 1.0) * table._indexed
        assert counts[nan_rows[0]] == 0  # the virtual root's edges touch nothing
        rows = table.live_rows()
        assert np.array_equal(table.count_hits(rows, centres, reach), expected[rows])
        # Subtracting the same discs undoes them exactly.
        hits(table, centres, reach, -1, counts)
        assert not counts.any()
        # Moves in one pass: the new discs' contacts minus the old ones' (some discs only
        # appear, some only vanish: reach -1 on the other side).
        moved = centres + rng.normal(0.0, 0.4, centres.shape)
        new_reach = reach * rng.uniform(0.8, 1.2, len(reach))
        old_reach = reach.copy()
        old_reach[:2], new_reach[2:4] = -1.0, -1.0
        move(table, centres, old_reach, moved, new_reach, counts)
        expected = touching(table, moved[new_reach > 0], new_reach[new_reach > 0])
        expected -= touching(table, centres[old_reach > 0], old_reach[old_reach > 0])
        assert np.array_equal(counts, expected) and expected.any()
        counts[:] = 0
        # Drop some rows, add more (reusing them, some longer than any before), so the
        # grid sees stale, reused and unindexed rows before its next rebuild.
        live = np.setdiff1d(table.live_rows(), nan_rows)  # the virtual root's edge stays
        table.drop(rng.choice(live, size=len(live) // 5, replace=False))
        add(table, rng, int(rng.integers(100, 1500)), twins=0.5, step=3.0)


def test_dropped_rows_are_reused_and_counted() -> None:
    rng = np.random.default_rng(0)
    table = EdgeTable(capacity=4)
    rows = add(table, rng, 10)
    assert table.m == 10 and table.n_live == 10
    table.drop(rows[[2, 5]])
    assert table.n_live == 8 and not table.live[rows[[2, 5]]].any()
    again = add(table, rng, 3)
    assert sorted(again.tolist())[:2] == [2, 5] and table.m == 11
    assert table.live[again].all() and table.n_live == 11
    assert np.array_equal(table.cost[again], table.base[again])
    assert not table.blockers[again].any()


def test_costs_are_written_only_through_set_cost() -> None:
    """A direct write would leave the Dijkstra's copy of the costs stale: it raises."""
    rng = np.random.default_rng(1)
    table = EdgeTable()
    rows = add(table, rng, 5)
    with pytest.raises(ValueError, match="read-only"):
        table.cost[rows[0]] = np.inf
    table.set_cost(rows[:2], [np.inf, 7.0])
    assert table.cost[rows[0]] == np.inf and table.cost[rows[1]] == 7.0


def test_segments_hit_agrees_with_the_numpy_distance() -> None:
    rng = np.random.default_rng(3)
    _, _, _, a, b = random_edges(rng, 2000)
    centres = rng.uniform(0.0, 20.0, (5, 2))
    reach = rng.uniform(0.2, 1.0, 5)
    expected = np.zeros(len(a), bool)
    for c, r in zip(centres, reach):
        expected |= distance(a, b, c) < r
    assert expected.any() and not expected.all()
    assert np.array_equal(segments_hit(a, b, centres, reach), expected)


def test_a_segment_and_its_reverse_get_the_same_answer_at_the_boundary() -> None:
    """Discs whose reach is the segment's distance up to rounding: the answer must not
    depend on the direction, as an edge and its reverse share one grid entry (and rows
    added since the grid was built are tested each its own way round)."""
    rng = np.random.default_rng(4)
    _, _, _, a, b = random_edges(rng, 3000)
    along = rng.uniform(-0.3, 1.3, (len(a), 1))  # beside the segment or past an end
    normal = np.c_[a[:, 1] - b[:, 1], b[:, 0] - a[:, 0]]
    centres = a + along * (b - a) + rng.uniform(-1.0, 1.0, (len(a), 1)) * normal
    reach = [distance(a[i : i + 1], b[i : i + 1], centres[i])[0] for i in range(len(a))]

    def each(p: np.ndarray, q: np.ndarray) -> list[bool]:
        return [bool(segments_hit(p[i : i + 1], q[i : i + 1], centres[i : i + 1], reach[i])[0])
                for i in range(len(p))]  # fmt: skip

    forward, backward = each(a, b), each(b, a)
    assert forward == backward
    assert 0 < sum(forward) < len(forward)  # rounding goes both ways at the boundary


def test_subtree_mask_matches_a_walk_over_the_children() -> None:
    rng = np.random.default_rng(1)
    n = 400
    parent = np.array([-1] + [int(rng.integers(0, v)) for v in range(1, n)], dtype=np.int64)
    parent[rng.choice(np.arange(1, n), 20, replace=False)] = -1  # a forest, dead nodes too
    children = [[] for _ in range(n)]
    for v, p in enumerate(parent):
        if p >= 0:
            children[p].append(v)
    roots = rng.choice(n, 6, replace=False)
    expected = np.zeros(n, bool)
    stack = list(roots)
    while stack:
        v = stack.pop()
        expected[v] = True
        stack += children[v]
    assert 6 < expected.sum() < n
    assert np.array_equal(subtree_mask(parent, n, roots.astype(np.int64)), expected)
    assert not subtree_mask(parent, n, np.zeros(0, np.int64)).any()


def test_shortest_paths_match_scipy_with_zero_edges_after_blocks_drops_and_adds() -> None:
    """Cost-to-root against scipy's Dijkstra over the live, unblocked edges (zero-cost
    ones kept), exactly; every successor is a stored edge that gives the distance, and
    they form a tree into the root."""
    rng = np.random.default_rng(2)
    n = 60
    pairs = np.unique(rng.integers(0, n, (600, 2)), axis=0)
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    table = EdgeTable(capacity=8)
    k = len(pairs) - 40
    ends = np.zeros((len(pairs), 2))
    cost = rng.uniform(0.0, 3.0, len(pairs))
    cost[::7] = 0.0  # zero-cost edges (the virtual root's) must stay edges
    table.add(pairs[:k, 0], pairs[:k, 1], cost[:k], cost[:k], np.zeros(k, bool), ends[:k], ends[:k])
    unreachable = 0
    for step in range(4):
        if step == 1:  # weights only: blocked edges and a drop
            table.set_cost(rng.choice(table.live_rows(), 30, replace=False), np.inf)
            table.drop(rng.choice(table.live_rows(), 25, replace=False))
        if step == 2:  # new edges (reusing the dropped rows): the structure changes
            rest = slice(k, None)
            table.add(pairs[rest, 0], pairs[rest, 1], cost[rest], cost[rest],
                      np.zeros(len(pairs) - k, bool), ends[rest], ends[rest])  # fmt: skip
        if step == 3:  # cut node 5 off: every edge out of it blocked
            table.set_cost(table.live_rows()[table.v[table.live_rows()] == 5], np.inf)
        dist, succ = table.shortest_paths(n, 0)
        rows = table.live_rows()
        c, v, u = table.cost[rows], table.v[rows], table.u[rows]
        finite = np.isfinite(c)
        oracle = csr_matrix((c[finite], (u[finite], v[finite])), shape=(n, n))
        assert oracle.nnz == finite.sum()  # the zeros are stored, so they are edges
        assert np.array_equal(dist, dijkstra(oracle, indices=0))
        edge = {(a, b): w for a, b, w in zip(v.tolist(), u.tolist(), c.tolist())}
        for x in range(1, n):
            if np.isinf(dist[x]):
                assert succ[x] == -1
                unreachable += 1
                continue
            assert dist[x] == dist[succ[x]] + edge[(x, int(succ[x]))]
            walk, y = 0, x
            while y != 0 and walk <= n:
                y, walk = int(succ[y]), walk + 1
            assert y == 0
        assert succ[0] == -1 and dist[0] == 0.0
    assert unreachable > 0  # the cut-off node (step 3) at least
    assert table.live[rows].all() and len(rows) == len(pairs) - 25


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 50), density=st.floats(0.02, 0.4),
       block=st.floats(0.0, 0.5), free=st.floats(0.0, 1.0))  # fmt: skip
def test_repair_paths_equal_a_fresh_search_after_blocks_and_frees(seed, n, density, block, free):
    """A batch applied to exact shortest paths: rows blocked (their starts' subtrees lose
    their paths when it was the parent edge) and blocked rows freed. The repair equals a
    fresh search and scipy's, exactly; successors are stored edges giving the distance."""
    rng = np.random.default_rng(seed)
    pairs = np.array([(a, b) for a in range(n) for b in range(n) if a != b])
    pairs = pairs[rng.uniform(size=len(pairs)) < density]
    k = len(pairs)
    table = EdgeTable(capacity=8)
    cost = rng.uniform(0.0, 3.0, k)
    cost[rng.uniform(size=k) < 0.1] = 0.0  # zero-cost edges, as the virtual root's
    ends = np.zeros((k, 2))
    rows = table.add(pairs[:, 0], pairs[:, 1], cost, cost, np.zeros(k, bool), ends, ends)
    table.set_cost(rows[rng.uniform(size=k) < 0.2], np.inf)  # blocked before the batch
    dist, succ = table.shortest_paths(n, 0)
    was_blocked = np.isinf(table.cost[rows])
    blocked = rows[~was_blocked & (rng.uniform(size=k) < block)]
    freed = rows[was_blocked & (rng.uniform(size=k) < free)]
    table.set_cost(blocked, np.inf)
    table.set_cost(freed, table.base[freed])
    v = table.v[blocked]
    lost = subtree_mask(succ, n, v[succ[v] == table.u[blocked]])
    changed = table.repair_paths(dist, succ, lost, freed)
    fresh, _ = table.shortest_paths(n, 0)
    c = table.cost[rows]
    ok = np.isfinite(c)
    oracle = dijkstra(csr_matrix((c[ok], (pairs[ok, 1], pairs[ok, 0])), shape=(n, n)), indices=0)
    assert np.array_equal(dist, fresh) and np.array_equal(dist, oracle)
    assert changed[lost].all()
    edge = {(a, b): w for a, b, w in zip(pairs[:, 0].tolist(), pairs[:, 1].tolist(), c.tolist())}
    for x in range(1, n):
        if np.isinf(dist[x]):
            assert succ[x] == -1
        else:
            assert dist[x] == dist[succ[x]] + edge[(x, int(succ[x]))]
