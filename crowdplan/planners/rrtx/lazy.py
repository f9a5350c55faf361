"""Lazy shortest paths to the root: the whole search that costs an edge only when needed.

When people's prediction is refreshed, nearly every edge of a space-time tree changes
cost, and computing them all (the people-cost kernel,
:mod:`crowdplan.costmaps.people_kernel`) was most of an update. But a node's shortest
path takes one out-edge, and an edge whose travel time alone (a lower bound on its cost:
people only add to it) plus the cost-to-goal of its end already exceeds the node's best
cannot be that edge. So the refresh stores each edge's lower bound, marks it *pending*
(``EdgeTable.pending``) and runs the Dijkstra from the root below, which costs a pending
edge only when it is the best candidate of the node on top of the heap (lazy evaluation,
as in LazyPRM or Lazy Weighted A*; here for a whole shortest-path tree):

* pop node ``x``; if its candidate edge is pending, cost it exactly (the kernel, one edge),
  then take ``x``'s best candidate again among its out-edges to settled nodes (pending
  ones at their bound) and push it back; the key only rises (bounds are lower bounds);
* once the candidate on top is exact, ``x`` is settled at that key: every other candidate
  is at least as costly (its bound is), and so is any path through an unsettled node
  (keys are popped in increasing order, costs are >= 0).

The result is the whole search's (:meth:`EdgeTable.shortest_paths` on all exact costs),
distances and successors, to the bit: an edge's cost is the same kernel and the same sum
either way, so the minima are the same, and both give a tie to the successor of smallest
id (ties are common in space-time: away from people a cost is a sum of durations, and
two routes to the same goal node often round to the same double). Every parent edge is
exact. Edges left pending keep their bound and flag;
:class:`~crowdplan.planners.rrtx.tree.RRTX` costs them when a node-by-node step could
take them (``TreeRepair._resolve``). An edge the compiled evaluator cannot finish (an isotropic pair
beyond the range of its series, which needs scipy's non-central chi-square, or more
integration pieces than its scratch holds) pauses the search: it is costed in Python
(``SpaceTimeSpace.edge_costs``) and the search resumes where it stopped.

On the replanning benchmark a refresh costs 17-41% of the edges it takes and runs
1.7-2.8x faster (``docs/design/rrtx.md``, "Lazy refresh").
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numpy.typing import NDArray

from crowdplan.costmaps.people_kernel import QUAD, add_sample, edge_pass, scratch
from crowdplan.planners.rrtx.graph import EdgeTable, _new_heap, _pop, _push_or_lower
from crowdplan.planners.rrtx.spaces import SpaceTimeSpace


@nb.njit(cache=True, nogil=True)
def _edge_cost(a, b, P, par, quad, cost_dt, w_pred, w_prox, buf, work, cache):
    """Cost of the space-time edge ``a -> b`` as ``SpaceTimeSpace.edge_costs`` gives it (the
    same kernel, the same sums in the same order): ``(cost, people > 0, ok)``; ``ok`` is
    False where Python must finish it (an isotropic pair beyond the compiled series' range,
    or more pieces than ``buf`` holds).
    ``buf`` (3, m): the samples' weights, ``log(1 - P)`` and proxemic maxima."""
    dt = b[2] - a[2]
    k = max(1, math.ceil(dt / cost_dt - 1e-9))
    if k > buf.shape[1]:
        return 0.0, False, False
    A, B = np.empty((1, 3)), np.empty((1, 3))
    A[0, :], B[0, :] = a, b
    k_of = np.full(1, k, np.int64)
    first = np.zeros(1, np.int64)
    seg = np.empty(k, np.int64)
    wts, log_free, best = buf[0], buf[1], buf[2]
    iso = np.empty((0, 4))
    n_iso = edge_pass(0, A, B, k_of, first, P, par, quad, seg, wts, log_free, best, iso, -1,
                       work, cache)  # fmt: skip
    if n_iso:
        return 0.0, False, False
    pred, prox = np.zeros(1), np.zeros(1)
    for s in range(k):  # the whole pass's sums (_edge_sums), in the same order
        add_sample(s, 0, log_free, wts, best, pred, prox)
    people = w_pred * pred[0] + w_prox * prox[0]
    return dt + people, people > 0, True


@nb.njit(cache=True, nogil=True, inline="always")
def _retake(x, out_ptr, heads, pos, cost, dist, succ, via, settled, heap_d, heap_v, where,
            size):  # fmt: skip
    """Node ``x`` (on top of the heap) takes its best candidate again, among its out-edges
    to settled nodes, and goes back into the heap with it (none: it stays out, at inf)."""
    size = _pop(heap_d, heap_v, where, size)
    best, to, k_best = np.inf, -1, -1
    for j in range(out_ptr[x], out_ptr[x + 1]):
        u = heads[j]
        if settled[u]:
            c = dist[u] + cost[pos[j]]
            if c < best or (c == best and u < to):  # a tie: the smallest id, as _settle
                best, to, k_best = c, u, pos[j]
    dist[x], succ[x], via[x] = best, to, k_best
    if best < np.inf:
        size = _push_or_lower(heap_d, heap_v, where, size, x, best)
    return size


@nb.njit(cache=True, nogil=True)
def _lazy_settle(indptr, tails, cost, pending, out_ptr, heads, pos, X, dist, succ, via,
                 settled, heap_d, heap_v, where, size, P, par, quad, cost_dt, w_pred, w_prox,
                 sensitive, evaluated, buf, retake_top):  # fmt: skip
    """Dijkstra's loop (:func:`~crowdplan.planners.rrtx.graph._settle`) with pending edges
    at their lower bounds, costed when on top (module docstring). Returns ``(size, k)``: ``k``
    -1 when done, else the edge (position) Python must cost before resuming with
    ``retake_top``."""
    work, cache = scratch(P.shape[0], par, quad)
    if retake_top:
        size = _retake(heap_v[0], out_ptr, heads, pos, cost, dist, succ, via, settled, heap_d,
                       heap_v, where, size)  # fmt: skip
    while size:
        d, x = heap_d[0], heap_v[0]
        k = via[x]
        if k >= 0 and pending[k]:
            c, sens, ok = _edge_cost(X[x], X[succ[x]], P, par, quad, cost_dt, w_pred, w_prox,
                                     buf, work, cache)  # fmt: skip
            if not ok:
                return size, k
            cost[k], sensitive[k] = c, sens
            pending[k], evaluated[k] = False, True
            size = _retake(x, out_ptr, heads, pos, cost, dist, succ, via, settled, heap_d,
                           heap_v, where, size)  # fmt: skip
            continue
        size = _pop(heap_d, heap_v, where, size)
        settled[x] = True
        for j in range(indptr[x], indptr[x + 1]):
            y = tails[j]
            if settled[y]:
                continue
            c = d + cost[j]
            if c < dist[y] or (c == dist[y] and x < succ[y]):
                dist[y], succ[y], via[y] = c, x, j
                size = _push_or_lower(heap_d, heap_v, where, size, y, c)
    return size, -1


def lazy_shortest_paths(
    edges: EdgeTable,
    n: int,
    root: int,
    X: NDArray[np.float64],
    space: SpaceTimeSpace,
    max_dt: float,
) -> tuple[NDArray[np.float64], NDArray[np.int64], int]:
    """What :meth:`EdgeTable.shortest_paths` gives on the exact costs, costing only the
    pending edges that could be a node's best (module docstring); those are stored in
    ``edges`` as exact. Returns ``(dist, succ, edges costed)``.

    ``X`` holds the node states (row ``i`` node ``i``), ``space`` the people cost of the
    pending edges (its ``cost_lower_bound`` is what they hold), ``max_dt`` the longest
    duration of an edge (s), which sizes the evaluator's scratch."""
    st = edges.structure(n)
    out_ptr, heads, pos = st.out_edges()
    pending = edges.pending[st.rows]
    sensitive = np.zeros(len(st.rows), np.bool_)
    evaluated = np.zeros(len(st.rows), np.bool_)
    dist = np.full(n, np.inf)
    succ = np.full(n, -1, np.int64)
    via = np.full(n, -1, np.int64)
    settled = np.zeros(n, np.bool_)
    heap_d, heap_v, where = _new_heap(n)
    dist[root] = 0.0
    size = _push_or_lower(heap_d, heap_v, where, 0, root, 0.0)
    pc = space.people_cost
    assert pc is not None, "pending edges without a people cost"
    P, par = pc.kernel_args()
    buf = np.zeros((3, math.ceil(max(max_dt, 0.0) / pc.cost_dt) + 2))
    args = (space.prediction_weight, space.proxemic_weight, sensitive, evaluated, buf)
    size, k = _lazy_settle(st.indptr, st.tails, st.cost, pending, out_ptr, heads, pos, X, dist,
                           succ, via, settled, heap_d, heap_v, where, size, P, par, QUAD,
                           pc.cost_dt, *args, False)  # fmt: skip
    while k >= 0:  # an edge for Python: cost it, resume
        x = int(heap_v[0])
        c, s = space.edge_costs(X[x][None], X[succ[x]][None])
        st.cost[k], sensitive[k], pending[k], evaluated[k] = c[0], s[0], False, True
        size, k = _lazy_settle(st.indptr, st.tails, st.cost, pending, out_ptr, heads, pos, X,
                               dist, succ, via, settled, heap_d, heap_v, where, size, P, par,
                               QUAD, pc.cost_dt, *args, True)  # fmt: skip
    done = np.flatnonzero(evaluated)
    edges.store_exact(st.rows[done], st.cost[done], sensitive[done])
    return dist, succ, len(done)
