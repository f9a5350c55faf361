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


@nb.njit(cache=True, inline="always")
def _edge_crowd(field, base, centre_ptr, centre, centre_len, e):  # pragma: no cover - compiled
    s = 0.0
    for k in range(centre_ptr[e], centre_ptr[e + 1]):
        s += field[base + centre[k]] * centre_len[k]
    return s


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
    blocked, field, has_field, crowd_weight, ni, nj, n_shapes, m, pad, wp, res, gx, gy, v_max,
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
                c = c + crowd_weight * _edge_crowd(field, base, centre_ptr, centre, centre_len, e)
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
    blocked, field, has_field, crowd_weight, ni, nj, n_shapes, m, pad, wp,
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
            c = c + crowd_weight * _edge_crowd(field, base, centre_ptr, centre, centre_len, e)
        total = cx + c
        if total < best:
            best, best_x, best_p = total, x, prims[e]
    return best, best_x, best_p


@nb.njit(cache=True)
def improved_children(
    z, cost, rtol, out_nodes, out_prims, out_cost,
    ptr, prims, di, dj, other_shape, base_cost, touch_ptr, touch, centre_ptr, centre, centre_len,
    blocked, field, has_field, crowd_weight, ni, nj, n_shapes, m, pad, wp,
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
            c = c + crowd_weight * _edge_crowd(field, base, centre_ptr, centre, centre_len, e)
        new = cz + c
        if new < old - rtol * new:
            out_nodes[k] = y
            out_prims[k] = prims[e]
            out_cost[k] = new
            k += 1
    return k
