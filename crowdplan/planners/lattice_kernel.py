"""Compiled (numba) kernels over the primitive graph of :mod:`~crowdplan.planners.lattice_astar`.

The graph is regular: the edges out of (or into) a lattice state are the
library's primitives of its shape, translated to it, so every edge is index
arithmetic on a few flat arrays (:class:`PackedTemplates`): the lattice offset
of the other end, its shape, the primitive cost ``J``, and the flat offsets
(in the padded map) of the touched cells and of the centreline cells with
their lengths. The kernels test and cost one edge at a time with an early exit
on the first blocked cell, where the numpy path of
:meth:`LatticeGraph.edges` evaluates every edge of a shape at once.

* :func:`astar_run` is the search loop of lattice A*: the same algorithm, edge
  cost, heuristic and tie order (a binary heap on ``(f, state id)``, which is
  the order ``heapq`` gives the tuples the Python loop pushed), resumable, so
  the caller can check the wall clock between chunks of expansions and grow
  the heap.
* :func:`best_parent` and :func:`improved_children` are RRT*-MP's choose-parent
  and rewire evaluations on one state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np
from numpy.typing import NDArray

from crowdplan.costmaps.edge_kernels import cells_integral

__all__ = ["PackedTemplates", "astar_run", "best_parent", "improved_children", "pack"]

# Status codes of astar_run.
FOUND = 0
EXHAUSTED = 1  # the open list is empty: no path
BUDGET = 2  # more expansions than the budget
CHUNK = 3  # the chunk of expansions is done: call again
HEAP_FULL = 4  # grow the heap arrays and call again


@dataclass(frozen=True, eq=False)
class PackedTemplates:
    """The templates of every shape in one direction, concatenated (see the module docstring).

    Entries ``ptr[s]:ptr[s + 1]`` are the edges of shape ``s``; entry ``e``'s
    touched cells are ``touch[touch_ptr[e]:touch_ptr[e + 1]]`` (flat offsets
    from the anchor node's cell in the padded map) and its centreline cells
    and lengths ``centre``/``centre_len`` over ``centre_ptr`` likewise.
    """

    ptr: NDArray[np.int64]
    prims: NDArray[np.int64]
    di: NDArray[np.int64]
    dj: NDArray[np.int64]
    other_shape: NDArray[np.int64]
    base_cost: NDArray[np.float64]
    touch_ptr: NDArray[np.int64]
    touch: NDArray[np.int64]
    centre_ptr: NDArray[np.int64]
    centre: NDArray[np.int64]
    centre_len: NDArray[np.float64]

    @property
    def max_degree(self) -> int:
        """Most edges of any shape."""
        return int(np.diff(self.ptr).max(initial=0))

    def arrays(self) -> tuple[NDArray, ...]:
        """The arrays in the kernels' argument order."""
        return (
            self.ptr, self.prims, self.di, self.dj, self.other_shape, self.base_cost,
            self.touch_ptr, self.touch, self.centre_ptr, self.centre, self.centre_len,
        )  # fmt: skip


def pack(templates: list) -> PackedTemplates:
    """Concatenate per-shape ``_Template`` objects of :mod:`lattice_astar` into one."""
    counts = [len(t.prims) for t in templates]
    ptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)

    def csr(values: str, seg: str) -> tuple[NDArray, NDArray]:
        ptrs, offset = [], 0
        for t in templates:
            vals = getattr(t, values)
            ptrs.append(np.asarray(getattr(t, seg), np.int64) + offset)
            offset += len(vals)
        return np.concatenate([*ptrs, [offset]]).astype(np.int64), np.concatenate(
            [getattr(t, values) for t in templates]
        )

    tptr, touch = csr("touch", "touch_seg")
    cptr, centre = csr("centre", "centre_seg")
    clen = np.concatenate([t.centre_len for t in templates]).astype(np.float64)

    def cat(name: str, dtype: type) -> NDArray:
        return np.ascontiguousarray(np.concatenate([getattr(t, name) for t in templates]), dtype)

    return PackedTemplates(
        ptr, cat("prims", np.int64), cat("di", np.int64), cat("dj", np.int64),
        cat("other_shape", np.int64), cat("base_cost", np.float64), tptr,
        touch.astype(np.int64), cptr, centre.astype(np.int64), clen,
    )  # fmt: skip


# ------------------------------------------------------------------ edges
@nb.njit(cache=True, inline="always")
def _edge_free(blocked, base, touch_ptr, touch, e):  # pragma: no cover - compiled
    for k in range(touch_ptr[e], touch_ptr[e + 1]):
        if blocked[base + touch[k]]:
            return False
    return True


# ------------------------------------------------------------------- heap
@nb.njit(cache=True, inline="always")
def _less(fa, na, fb, nb_):  # pragma: no cover - compiled
    return fa < fb or (fa == fb and na < nb_)


@nb.njit(cache=True)
def _push(keys, nodes, n, f, node):  # pragma: no cover - compiled
    i = n
    while i > 0:
        p = (i - 1) >> 1
        if not _less(f, node, keys[p], nodes[p]):
            break
        keys[i] = keys[p]
        nodes[i] = nodes[p]
        i = p
    keys[i] = f
    nodes[i] = node


@nb.njit(cache=True)
def _pop(keys, nodes, n):  # pragma: no cover - compiled
    """Remove the root of the heap of size n > 0 (the caller has read it)."""
    n -= 1
    f = keys[n]
    node = nodes[n]
    i = 0
    while True:
        c = 2 * i + 1
        if c >= n:
            break
        if c + 1 < n and _less(keys[c + 1], nodes[c + 1], keys[c], nodes[c]):
            c += 1
        if not _less(keys[c], nodes[c], f, node):
            break
        keys[i] = keys[c]
        nodes[i] = nodes[c]
        i = c
    keys[i] = f
    nodes[i] = node


# ------------------------------------------------------------------- A*
@nb.njit(cache=True)
def astar_run(
    g, parent, via, closed, is_goal, keys, nodes, n, expansions, budget, chunk_end,
    ptr, prims, di, dj, other_shape, base_cost, touch_ptr, touch, centre_ptr, centre, centre_len,
    blocked, field, has_field, cost_field_weight, ni, nj, n_shapes, m, pad, wp, res, gx, gy, v_max,
):  # fmt: skip  # pragma: no cover - compiled
    """Run lattice A* from the heap ``keys``/``nodes`` of size ``n``.

    Returns ``(status, goal state or -1, heap size, expansions)``. The caller
    seeds ``g`` and the heap with the roots; on ``CHUNK`` or ``HEAP_FULL`` it
    calls again with the returned heap size and expansions (``HEAP_FULL``
    after growing the heap arrays), which resumes the same search.
    """
    max_degree = 0
    for s in range(n_shapes):
        max_degree = max(max_degree, ptr[s + 1] - ptr[s])
    cap = len(keys)
    while n > 0:
        if expansions >= chunk_end:
            return CHUNK, -1, n, expansions
        if n - 1 + max_degree > cap:
            return HEAP_FULL, -1, n, expansions
        u = nodes[0]
        _pop(keys, nodes, n)
        n -= 1
        if closed[u]:
            continue
        closed[u] = True
        if is_goal[u]:
            return FOUND, u, n, expansions
        expansions += 1
        if expansions > budget:
            return BUDGET, -1, n, expansions
        p, s = divmod(u, n_shapes)
        j, i = divmod(p, ni)
        base = (m * j + pad) * wp + (m * i + pad)
        gu = g[u]
        for e in range(ptr[s], ptr[s + 1]):
            oi = i + di[e]
            oj = j + dj[e]
            if oi < 0 or oi >= ni or oj < 0 or oj >= nj:
                continue
            v = (oj * ni + oi) * n_shapes + other_shape[e]
            # the crowd term is >= 0, so gu + base_cost is a lower bound of the
            # new cost: an edge that cannot improve v is not collision checked
            if closed[v] or not gu + base_cost[e] < g[v]:
                continue
            if not _edge_free(blocked, base, touch_ptr, touch, e):
                continue
            c = base_cost[e]
            if has_field:
                c = c + cost_field_weight * cells_integral(
                    field, base, centre_ptr, centre, centre_len, e
                )
            ng = gu + c
            if not ng < g[v]:
                continue
            g[v] = ng
            parent[v] = u
            via[v] = prims[e]
            h = math.hypot((m * oi + 0.5) * res - gx, (m * oj + 0.5) * res - gy) / v_max
            _push(keys, nodes, n, ng + h, v)
            n += 1
    return EXHAUSTED, -1, n, expansions


# ---------------------------------------------------------------- RRT*-MP
@nb.njit(cache=True)
def best_parent(
    z, cost,
    ptr, prims, di, dj, other_shape, base_cost, touch_ptr, touch, centre_ptr, centre, centre_len,
    blocked, field, has_field, cost_field_weight, ni, nj, n_shapes, m, pad, wp,
):  # fmt: skip  # pragma: no cover - compiled
    """Cheapest ``cost[x] + c(x -> z)`` over free edges into ``z`` from states of finite cost.

    ``ptr`` ... ``centre_len`` are the backward templates. Returns
    ``(total, parent, primitive)``, ``(inf, -1, -1)`` if no edge qualifies.
    """
    p, s = divmod(z, n_shapes)
    j, i = divmod(p, ni)
    best, best_x, best_p = np.inf, -1, -1
    for e in range(ptr[s], ptr[s + 1]):
        oi = i + di[e]
        oj = j + dj[e]
        if oi < 0 or oi >= ni or oj < 0 or oj >= nj:
            continue
        x = (oj * ni + oi) * n_shapes + other_shape[e]
        cx = cost[x]
        if not cx + base_cost[e] < best:  # also skips states outside the tree (inf)
            continue
        # the backward template's cell offsets are relative to z's cell
        base = (m * j + pad) * wp + (m * i + pad)
        if not _edge_free(blocked, base, touch_ptr, touch, e):
            continue
        c = base_cost[e]
        if has_field:
            crowd = cells_integral(field, base, centre_ptr, centre, centre_len, e)
            c = c + cost_field_weight * crowd
        total = cx + c
        if total < best:
            best, best_x, best_p = total, x, prims[e]
    return best, best_x, best_p


@nb.njit(cache=True)
def improved_children(
    z, cost, rtol, out_nodes, out_prims, out_cost,
    ptr, prims, di, dj, other_shape, base_cost, touch_ptr, touch, centre_ptr, centre, centre_len,
    blocked, field, has_field, cost_field_weight, ni, nj, n_shapes, m, pad, wp,
):  # fmt: skip  # pragma: no cover - compiled
    """Tree states ``y`` that ``z`` reaches over a free edge with ``cost[z] + c < cost[y]``.

    ``ptr`` ... ``centre_len`` are the forward templates. Writes them, the
    primitives and the new costs into the ``out_*`` arrays (room for the
    largest template) in template order; returns how many.
    """
    p, s = divmod(z, n_shapes)
    j, i = divmod(p, ni)
    cz = cost[z]
    base = (m * j + pad) * wp + (m * i + pad)
    k = 0
    for e in range(ptr[s], ptr[s + 1]):
        oi = i + di[e]
        oj = j + dj[e]
        if oi < 0 or oi >= ni or oj < 0 or oj >= nj:
            continue
        y = (oj * ni + oi) * n_shapes + other_shape[e]
        old = cost[y]
        lower = cz + base_cost[e]
        if not (old < np.inf and lower < old - rtol * lower):
            continue
        if not _edge_free(blocked, base, touch_ptr, touch, e):
            continue
        c = base_cost[e]
        if has_field:
            crowd = cells_integral(field, base, centre_ptr, centre, centre_len, e)
            c = c + cost_field_weight * crowd
        new = cz + c
        if new < old - rtol * new:
            out_nodes[k] = y
            out_prims[k] = prims[e]
            out_cost[k] = new
            k += 1
    return k


# ------------------------------------------------------- RRT*-MP, whole loop
# Status codes of rrt_run.
IMPROVED = 0  # the best goal cost went down: the caller records it, then calls again
ITERATIONS = 1  # the chunk of iterations is done


@nb.njit(cache=True)
def rrt_seed(seed):  # pragma: no cover - compiled
    """Seed the kernels' random stream (numba's own generator, one per thread)."""
    np.random.seed(seed)  # noqa: NPY002 - numba has only the legacy generator


@nb.njit(cache=True, inline="always")
def _rand_index(n):  # pragma: no cover - compiled
    return np.random.randint(0, n)  # noqa: NPY002


@nb.njit(cache=True)
def _attach(node, par, prim, c, tree):  # pragma: no cover - compiled
    """Make ``par`` the parent of ``node`` at cost ``c``; push the change down the subtree."""
    cost, parent, via, first, nxt, prv, nodes, size, stack = tree[:9]
    old_parent = parent[node]
    old = cost[node]
    if old_parent >= 0:  # unlink from the old parent's children
        if prv[node] >= 0:
            nxt[prv[node]] = nxt[node]
        else:
            first[old_parent] = nxt[node]
        if nxt[node] >= 0:
            prv[nxt[node]] = prv[node]
    elif old == np.inf:
        nodes[size[0]] = node
        size[0] += 1
        index_point(node, tree)
    parent[node] = par
    via[node] = prim
    prv[node] = -1
    nxt[node] = first[par]
    if first[par] >= 0:
        prv[first[par]] = node
    first[par] = node
    cost[node] = c
    if old < np.inf and first[node] >= 0:
        delta = c - old
        top = 0
        ch = first[node]
        while ch >= 0:
            stack[top] = ch
            top += 1
            ch = nxt[ch]
        while top > 0:
            top -= 1
            y = stack[top]
            cost[y] += delta
            ch = first[y]
            while ch >= 0:
                stack[top] = ch
                top += 1
                ch = nxt[ch]


@nb.njit(cache=True)
def index_point(node, tree):  # pragma: no cover - compiled
    """File ``node``'s lattice point in its bucket if it is the point's first tree state."""
    point_rep, bucket_head, point_next, dims = tree[9], tree[10], tree[11], tree[12]
    ni, n_shapes, b, nbi = dims[0], dims[1], dims[2], dims[3]
    p = node // n_shapes
    if point_rep[p] >= 0:
        return
    point_rep[p] = node
    j, i = divmod(p, ni)
    k = (j // b) * nbi + i // b
    point_next[p] = bucket_head[k]
    bucket_head[k] = p


@nb.njit(cache=True)
def _nearest_point(tree, qi, qj):  # pragma: no cover - compiled
    """The tree's lattice point nearest to ``(qi, qj)`` (Euclidean), by rings of buckets."""
    bucket_head, point_next, dims = tree[10], tree[11], tree[12]
    ni, b, nbi, nbj = dims[0], dims[2], dims[3], dims[4]
    bi, bj = qi // b, qj // b
    best, best_d2 = -1, np.iinfo(np.int64).max
    for r in range(max(nbi, nbj)):
        # a point r rings of buckets away is at least (r - 1) b + 1 steps away on one axis
        if best >= 0 and r >= 1 and ((r - 1) * b + 1) ** 2 >= best_d2:
            break
        for cj in range(bj - r, bj + r + 1):
            if cj < 0 or cj >= nbj:
                continue
            edge = cj == bj - r or cj == bj + r
            step = 1 if edge else 2 * r
            ci = bi - r
            while ci <= bi + r:
                if 0 <= ci < nbi:
                    p = bucket_head[cj * nbi + ci]
                    while p >= 0:
                        pj, pi = divmod(p, ni)
                        d2 = (pi - qi) ** 2 + (pj - qj) ** 2
                        if d2 < best_d2:
                            best, best_d2 = p, d2
                        p = point_next[p]
                if r == 0:
                    break
                ci += step
    return best


@nb.njit(cache=True)
def _steer(tree, q, tout, ni, nj, n_shapes):  # pragma: no cover - compiled
    """RRT's extend: the end nearest to point ``q`` of a primitive out of the nearest tree point."""
    qj, qi = divmod(q, ni)
    p = _nearest_point(tree, qi, qj)
    if p < 0:
        return -1
    x = tree[9][p]
    j, i = divmod(p, ni)
    s = x % n_shapes
    ptr, di, dj, other_shape = tout[0], tout[2], tout[3], tout[4]
    best, best_d2 = -1, np.iinfo(np.int64).max
    for e in range(ptr[s], ptr[s + 1]):
        oi, oj = i + di[e], j + dj[e]
        if oi < 0 or oi >= ni or oj < 0 or oj >= nj:
            continue
        d2 = (oi - qi) ** 2 + (oj - qj) ** 2
        if d2 < best_d2:
            best, best_d2 = (oj * ni + oi) * n_shapes + other_shape[e], d2
    return best


@nb.njit(cache=True)
def _pick_node(tree, opts, best_path, n_best, geo):  # pragma: no cover - compiled
    """A tree node to expand from (path, frontier and tournament rules of RRTStarMPConfig)."""
    cost, first, nodes, size = tree[0], tree[3], tree[6], tree[7]
    path_bias, frontier_bias, tournament = opts[2], opts[3], opts[4]
    ni, n_shapes, m, res, gx, gy, v_max = geo
    if path_bias > 0 and n_best > 0 and np.random.random() < path_bias:  # noqa: NPY002
        return best_path[_rand_index(n_best)]
    leaves = frontier_bias > 0 and np.random.random() < frontier_bias  # noqa: NPY002
    best, best_f = -1, np.inf
    for _ in range(tournament):
        node = nodes[_rand_index(size[0])]
        if leaves:
            for _ in range(15):
                if first[node] < 0:
                    break
                node = nodes[_rand_index(size[0])]
        if tournament == 1:
            return node
        j, i = divmod(node // n_shapes, ni)
        f = cost[node] + math.hypot((m * i + 0.5) * res - gx, (m * j + 0.5) * res - gy) / v_max
        if f < best_f:
            best, best_f = node, f
    return best


@nb.njit(cache=True)
def _sample(tree, opts, goals, free_points, best_path, n_best, geo, tout, nj):  # pragma: no cover
    """A lattice state id, or -1 for an expansion sample that leaves the lattice."""
    goal_bias, expand_bias = opts[0], opts[1]
    ni, n_shapes = geo[0], geo[1]
    u = np.random.random()  # noqa: NPY002
    if u < goal_bias:
        return goals[_rand_index(len(goals))]
    if u < goal_bias + expand_bias:
        node = _pick_node(tree, opts, best_path, n_best, geo)
        p, s = divmod(node, n_shapes)
        j, i = divmod(p, ni)
        ptr, di, dj, other_shape = tout[0], tout[2], tout[3], tout[4]
        cnt = ptr[s + 1] - ptr[s]
        if cnt == 0:
            return -1
        e = ptr[s] + _rand_index(cnt)
        oi, oj = i + di[e], j + dj[e]
        if oi < 0 or oi >= ni or oj < 0 or oj >= nj:
            return -1
        return (oj * ni + oi) * n_shapes + other_shape[e]
    q = free_points[_rand_index(len(free_points))]
    if opts[6] > 0 and np.random.random() < opts[6]:  # noqa: NPY002
        return _steer(tree, q, tout, ni, nj, n_shapes)
    return q * n_shapes + _rand_index(n_shapes)


@nb.njit(cache=True)
def rrt_run(
    it, it_end, best_cost, opts, tree, goals, free_points, best_path, n_best, sx, sy, rtol,
    out_nodes, out_prims, out_cost, tin, tout, mapargs, geo,
):  # fmt: skip  # pragma: no cover - compiled
    """RRT*-MP iterations ``it + 1`` to ``it_end`` (see :mod:`crowdplan.planners.rrtstar_mp`).

    ``opts`` is ``(goal_bias, expand_bias, path_bias, frontier_bias,
    tournament, informed, steer_bias)``; ``tree`` the arrays ``(cost, parent,
    via, first child, next sibling, previous sibling, nodes, size, stack,
    point representative, bucket head, next point in bucket, (ni, n_shapes,
    bucket size, buckets along i, buckets along j))``;
    ``tin``/``tout`` the backward/forward :meth:`PackedTemplates.arrays`;
    ``mapargs`` ``(blocked, field, has_field, cost_field_weight, ni, nj, n_shapes,
    m, pad, wp)``; ``geo`` ``(ni, n_shapes, m, res, gx, gy, v_max)``.
    Returns ``(status, iteration)``: ``IMPROVED`` as soon as an iteration
    lowers the best goal cost below ``best_cost``, else ``ITERATIONS``.
    """
    cost = tree[0]
    ni, nj, n_shapes, m = mapargs[4], mapargs[5], mapargs[6], mapargs[7]
    informed = opts[5]
    res, gx, gy, v_max = geo[3], geo[4], geo[5], geo[6]
    while it < it_end:
        it += 1
        z = _sample(tree, opts, goals, free_points, best_path, n_best, geo, tout, nj)
        if z < 0:
            continue
        if informed and best_cost < np.inf:
            j, i = divmod(z // n_shapes, ni)
            x, y = (m * i + 0.5) * res, (m * j + 0.5) * res
            lb = math.hypot(x - sx, y - sy) / v_max + math.hypot(x - gx, y - gy) / v_max
            if lb >= best_cost:
                continue
        total, par, prim = best_parent(z, cost, *tin, *mapargs)
        if par < 0 or not total < cost[z] - rtol * total:
            continue
        _attach(z, par, prim, total, tree)
        k = improved_children(z, cost, rtol, out_nodes, out_prims, out_cost, *tout, *mapargs)
        for q in range(k):
            y = out_nodes[q]
            # an earlier rewire of this loop may already have lowered y's cost
            if out_cost[q] < cost[y] - rtol * out_cost[q]:
                _attach(y, z, out_prims[q], out_cost[q], tree)
        c = np.inf
        for g in goals:
            c = min(c, cost[g])
        if c < best_cost:
            return IMPROVED, it
    return ITERATIONS, it
