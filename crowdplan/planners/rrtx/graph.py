"""RRTX's edge storage: edges as rows of parallel arrays, and a grid over them for disc queries.

RRTX changes many edges at once (people move, their costs change), so its edges live
in arrays, one row per edge, where a batch is one vectorised operation or one compiled
pass; the neighbour sets of each node map a neighbour to the row of their edge. Rows of
dropped edges are reused. Uniform grids over the edges' midpoints, one per class of edge
length and rebuilt when many rows were added since, find the edges a disc may touch
without a scan over all rows; a compiled Dijkstra from the goal (on an indexed 4-ary
heap) runs over a structure kept until an edge is added: the rows grouped by their goal
side, with a copy of their costs in that order (so the search streams through them),
which every cost write keeps up to date (:meth:`EdgeTable.set_cost`).

Examples
--------
>>> import numpy as np
>>> table = EdgeTable()
>>> # Two edges ending at the origin, from (1, 0) and from (2, 0).
>>> rows = table.add([1, 2], [0, 0], [1.0, 2.0], [1.0, 2.0], [False, False],
...                  np.array([[1.0, 0.0], [2.0, 0.0]]), np.zeros((2, 2)))
>>> disc, none = np.array([[1.5, 0.1]]), np.array([-1.0])  # a disc of reach 0.2 at x = 1.5
>>> changed, change = table.disc_changes(disc, none, disc, np.array([0.2]))  # it appears
>>> changed.tolist() == [rows[1]], change.tolist()
(True, [1])
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["ROOT", "EdgeTable", "segments_hit", "subtree_mask"]

#: The node every path of the tree runs to: the goal in the plane, the virtual root in
#: space-time (whose children are the goal nodes).
ROOT = 0


@nb.njit(cache=True, nogil=True, inline="always")
def _segment_hits(ax, ay, bx, by, cx, cy, reach):
    """Whether segment a -> b comes closer than ``reach`` to (cx, cy): the distance to the
    closest point (the projection clamped to the segment; squares compared, as a square
    root costs more than the rest of the test). NaN ends: never. Most candidates are
    far: rejected when the segment's bounding box is clearly out of reach (by a relative
    margin, so the exact test decides every close call). The ends are ordered first, so
    a -> b and b -> a get the same answer to the last bit: the two directions of an edge
    share one grid entry."""
    if bx < ax or (bx == ax and by < ay):
        ax, ay, bx, by = bx, by, ax, ay
    far = reach * (1.0 + 1e-6)
    if min(ax, bx) - cx > far or cx - max(ax, bx) > far:
        return False
    if min(ay, by) - cy > far or cy - max(ay, by) > far:
        return False
    dx = bx - ax
    dy = by - ay
    L2 = dx * dx + dy * dy
    s = ((cx - ax) * dx + (cy - ay) * dy) / L2 if L2 > 0 else 0.0
    s = min(max(s, 0.0), 1.0)
    ex = (ax + s * dx) - cx
    ey = (ay + s * dy) - cy
    return ex * ex + ey * ey < reach * reach


@nb.njit(cache=True, nogil=True)
def _count_touching(ends, centres, reach, out):
    """``out[k]``: how many discs touch segment ``ends[k]`` (x_a, y_a, x_b, y_b)."""
    for k in range(len(ends)):
        n = 0
        for j in range(len(centres)):
            if _segment_hits(ends[k, 0], ends[k, 1], ends[k, 2], ends[k, 3], centres[j, 0],
                             centres[j, 1], reach[j]):  # fmt: skip
                n += 1
        out[k] = n


def _touching(ends: NDArray[np.float64], centres: ArrayLike, reach: ArrayLike) -> NDArray:
    out = np.zeros(len(ends), np.int64)
    reach = np.asarray(reach, float).reshape(-1)
    if len(ends) and len(reach):
        _count_touching(np.ascontiguousarray(ends, float), _as_xy(centres), reach, out)
    return out


@nb.njit(cache=True, nogil=True, inline="always")
def _clamp_cell(f, n):
    """A cell index from a floored float, clamped to 0 .. n - 1 (no overflow far away)."""
    return 0 if f < 0 else (n - 1 if f > n - 1 else int(f))


@nb.njit(cache=True, nogil=True, inline="always")
def _change(ax, ay, bx, by, ox, oy, o_reach, nx_, ny_, n_reach):
    """+1 if only the new disc touches segment a -> b, -1 if only the old one, else 0
    (a reach <= 0: no disc on that side)."""
    was = o_reach > 0 and _segment_hits(ax, ay, bx, by, ox, oy, o_reach)
    now = n_reach > 0 and _segment_hits(ax, ay, bx, by, nx_, ny_, n_reach)
    return int(now) - int(was)


@nb.njit(cache=True, nogil=True, inline="always")
def _count_change(i, d, counts, seen, touched, n_touched):
    """``counts[i] += d``, and ``i`` listed in ``touched`` the first time."""
    counts[i] += d
    if not seen[i]:
        seen[i] = True
        touched[n_touched[0]] = i
        n_touched[0] += 1


@nb.njit(cache=True, nogil=True, inline="always")
def _near_cell(xa, ya, cell, cx, cy, r):
    """Whether the cell [xa, xa + cell] x [ya, ya + cell] comes within ``r`` of (cx, cy)
    (a relative margin, as the segment test's box)."""
    dx = max(xa - cx, 0.0, cx - (xa + cell))
    dy = max(ya - cy, 0.0, cy - (ya + cell))
    far = r * (1.0 + 1e-6)
    return dx * dx + dy * dy <= far * far


@nb.njit(cache=True, nogil=True, inline="always")
def _cell_inside(xa, ya, cell, cx, cy, r):
    """Whether the whole cell [xa, xa + cell] x [ya, ya + cell] lies within ``r`` of (cx,
    cy), by a relative margin (so the segment test would say the same for every segment
    through the cell)."""
    dx = max(abs(xa - cx), abs(xa + cell - cx))
    dy = max(abs(ya - cy), abs(ya + cell - cy))
    near = r * (1.0 - 1e-6)
    return dx * dx + dy * dy < near * near


@nb.njit(cache=True, nogil=True)
def _grid_changes(ends, live, order, twin, gends, start, nx, ny, x0, y0, cell, pad, fresh,
                  tail, old, old_reach, new, new_reach, counts, seen, touched,
                  n_touched):  # fmt: skip
    """For each disc change ``j`` (old disc -> new disc, a reach <= 0 for none):
    ``counts[row] += [new touches row] - [old touches row]`` over the live rows: the
    indexed rows in the cells within reach of either disc (midpoints; ``pad`` is the
    indexed rows' largest half-length; ``gends``: their ends in grid order; ``twin``: the
    row of the same segment the other way, or -1), then every row added since the grid
    was built (``tail``). One pass serves both discs of a move. The rows counted are
    listed once each in ``touched[:n_touched[0]]`` (``seen`` marks them)."""
    for j in range(len(new)):
        ox, oy, o_r = old[j, 0], old[j, 1], old_reach[j]
        qx, qy, q_r = new[j, 0], new[j, 1], new_reach[j]
        ro, rq = max(o_r, 0.0), max(q_r, 0.0)
        if o_r <= 0:  # the window from the new disc alone
            ox, oy = qx, qy
        if q_r <= 0:
            qx, qy = ox, oy
        i0 = _clamp_cell((min(ox - ro, qx - rq) - pad - x0) // cell, nx)
        i1 = _clamp_cell((max(ox + ro, qx + rq) + pad - x0) // cell, nx)
        j0 = _clamp_cell((min(oy - ro, qy - rq) - pad - y0) // cell, ny)
        j1 = _clamp_cell((max(oy + ro, qy + rq) + pad - y0) // cell, ny)
        for gy in range(j0, j1 + 1):
            ya = y0 + gy * cell
            for gx in range(i0, i1 + 1):
                xa = x0 + gx * cell
                # A segment within reach has its midpoint within reach + pad: skip the
                # cells (of midpoints) farther than that from both discs.
                near_old = o_r > 0 and _near_cell(xa, ya, cell, ox, oy, o_r + pad)
                if not near_old and not (q_r > 0 and _near_cell(xa, ya, cell, qx, qy, q_r + pad)):
                    continue
                # A segment passes through its midpoint: one from a cell inside both
                # discs touches both, and its count does not change.
                if (o_r > 0 and q_r > 0 and _cell_inside(xa, ya, cell, ox, oy, o_r)
                        and _cell_inside(xa, ya, cell, qx, qy, q_r)):  # fmt: skip
                    continue
                c = gy * nx + gx
                for k in range(start[c], start[c + 1]):
                    # Geometry first: it reads the grid's own (sequential) copy of the
                    # ends; the row's flags are looked up only for the few that change.
                    d = _change(gends[k, 0], gends[k, 1], gends[k, 2], gends[k, 3], ox, oy,
                                o_r, qx, qy, q_r)  # fmt: skip
                    if d != 0:
                        for i in (order[k], twin[k]):
                            if i >= 0 and live[i] and not fresh[i]:
                                _count_change(i, d, counts, seen, touched, n_touched)
        for k in range(len(tail)):
            i = tail[k]
            if live[i]:
                d = _change(ends[i, 0], ends[i, 1], ends[i, 2], ends[i, 3], ox, oy, o_r, qx,
                            qy, q_r)  # fmt: skip
                if d != 0:
                    _count_change(i, d, counts, seen, touched, n_touched)


def segments_hit(
    A: NDArray[np.float64], B: NDArray[np.float64], centres: ArrayLike, reach: ArrayLike
) -> NDArray[np.bool_]:
    """Whether any disc (centres (k, 2), reach) touches each segment ``A[i] -> B[i]``
    (only x and y are read): the edge table's test, for motions that are not edges."""
    return _touching(np.hstack([A[:, :2], B[:, :2]]), centres, reach) > 0


@nb.njit(cache=True, nogil=True)
def _bucket(cells, ncells):
    """Counting sort of rows by cell: the order and each cell's start in it."""
    start = np.zeros(ncells + 1, np.int64)
    for c in cells:
        start[c + 1] += 1
    for c in range(ncells):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(len(cells), np.int64)
    for k in range(len(cells)):
        c = cells[k]
        order[fill[c]] = k
        fill[c] += 1
    return order, start


@nb.njit(cache=True, nogil=True)
def _dijkstra_to_root(indptr, tails, cost, n, root):
    """Dijkstra from ``root`` over edges ``tails[k] -> u`` of cost ``cost[k]`` (inf for
    blocked and dropped edges) for ``k`` in ``indptr[u] .. indptr[u + 1]`` (see
    :func:`_settle`)."""
    dist = np.full(n, np.inf)
    succ = np.full(n, -1, np.int64)
    heap_d, heap_v, where = _new_heap(n)
    dist[root] = 0.0
    size = _push_or_lower(heap_d, heap_v, where, 0, root, 0.0)
    _settle(indptr, tails, cost, dist, succ, np.zeros(n, np.bool_), heap_d, heap_v, where, size)
    return dist, succ


@nb.njit(cache=True, nogil=True, inline="always")
def _settle(indptr, tails, cost, dist, succ, changed, heap_d, heap_v, where, size):
    """Dijkstra's loop on an indexed heap of nodes keyed by their distance (the first
    ``size`` entries; :func:`_push_or_lower`): pop the nearest, relax the edges into it.
    A node's distance and successor change (and ``changed`` is set) on a shorter path, or
    an equally short one through a successor of smaller id while the node is in the heap:
    a tie goes to the smallest id, whatever order the heap pops equal keys in (so the lazy
    search, :mod:`crowdplan.planners.rrtx.lazy`, takes the same successors)."""
    while size:
        d, u = heap_d[0], heap_v[0]
        size = _pop(heap_d, heap_v, where, size)
        for k in range(indptr[u], indptr[u + 1]):
            x = tails[k]
            c = d + cost[k]
            if c < dist[x] or (c == dist[x] and u < succ[x] and where[x] >= 0):
                dist[x] = c
                succ[x] = u
                changed[x] = True
                size = _push_or_lower(heap_d, heap_v, where, size, x, c)


@nb.njit(cache=True, nogil=True)
def _transpose(indptr, tails, n):
    """The edges grouped by their start instead: for ``j`` in ``out_ptr[x] .. out_ptr[x +
    1]``, ``heads[j]`` is the end ``u`` of an edge ``x -> u`` and ``pos[j]`` its index in
    ``tails`` (and in the cost array beside it)."""
    out_ptr = np.zeros(n + 1, np.int64)
    for k in range(len(tails)):
        out_ptr[tails[k] + 1] += 1
    for x in range(n):
        out_ptr[x + 1] += out_ptr[x]
    fill = out_ptr[:-1].copy()
    heads = np.empty(len(tails), tails.dtype)
    pos = np.empty(len(tails), np.int64)
    for u in range(n):
        for k in range(indptr[u], indptr[u + 1]):
            x = tails[k]
            heads[fill[x]] = u
            pos[fill[x]] = k
            fill[x] += 1
    return out_ptr, heads, pos


@nb.njit(cache=True, nogil=True)
def _repair_to_root(indptr, tails, cost, out_ptr, heads, pos, dist, succ, lost, offers,
                    offer_costs):  # fmt: skip
    """Lower ``dist``/``succ`` (in place) to the shortest paths to the root after a batch of
    changes, where ``dist`` was exact before it and is inf on the nodes that ``lost``
    their path (the subtrees below blocked parent edges) and unchanged elsewhere (still
    the cost of a path that is free). Only two kinds of node can then improve at first:
    one that lost its path, through an edge to a node that kept one, and the start of an
    edge that got cheaper (``offers``: (start, end) pairs, ``offer_costs`` their costs).
    Both are given their best such value and queued, and Dijkstra's loop runs from them
    (:func:`_settle`). Every queued value is a free path's cost, so the pops come in
    increasing order and each node's last improvement is final (Ramalingam and Reps'
    repair of a shortest-path tree). Returns which nodes changed."""
    n = len(dist)
    changed = lost.copy()
    heap_d, heap_v, where = _new_heap(n)
    size = 0
    for x in range(n):
        if not lost[x]:
            continue
        best, via = np.inf, -1
        for j in range(out_ptr[x], out_ptr[x + 1]):
            u = heads[j]
            c = cost[pos[j]] + dist[u]  # inf through a lost node
            if c < best:
                best, via = c, u
        if via >= 0:
            dist[x], succ[x] = best, via
            size = _push_or_lower(heap_d, heap_v, where, size, x, best)
    for i in range(len(offers)):
        x, u = offers[i, 0], offers[i, 1]
        c = offer_costs[i] + dist[u]
        if c < dist[x]:
            dist[x], succ[x], changed[x] = c, u, True
            size = _push_or_lower(heap_d, heap_v, where, size, x, c)
    _settle(indptr, tails, cost, dist, succ, changed, heap_d, heap_v, where, size)
    return changed


#: The heap's arity: a 4-ary heap is shallower than a binary one, and a node's children
#: share a cache line (measured: the Dijkstra 1.6x faster than a lazy binary heap).
_ARITY = 4


@nb.njit(cache=True, nogil=True, inline="always")
def _new_heap(n):
    """An empty indexed min-heap over nodes ``0 .. n-1``: keys, nodes, and each node's
    place in it (-1: not in it). Each node is in it at most once (decrease-key)."""
    return np.empty(n), np.empty(n, np.int64), np.full(n, -1, np.int64)


@nb.njit(cache=True, nogil=True, inline="always")
def _push_or_lower(heap_d, heap_v, where, size, v, d):
    """Key ``d`` for node ``v`` (inserted, or lowered: never raised); the new size."""
    i = where[v]
    if i < 0:
        i = size
        size += 1
    while i > 0:
        up = (i - 1) // _ARITY
        if heap_d[up] <= d:
            break
        heap_d[i], heap_v[i] = heap_d[up], heap_v[up]
        where[heap_v[i]] = i
        i = up
    heap_d[i], heap_v[i] = d, v
    where[v] = i
    return size


@nb.njit(cache=True, nogil=True, inline="always")
def _pop(heap_d, heap_v, where, size):
    """Remove the root (read it first); the new size."""
    where[heap_v[0]] = -1
    size -= 1
    if size == 0:
        return 0
    d, v = heap_d[size], heap_v[size]  # the last entry, moved down from the root
    i = 0
    while True:
        first = _ARITY * i + 1
        if first >= size:
            break
        child, low = first, heap_d[first]
        for j in range(first + 1, min(first + _ARITY, size)):
            if heap_d[j] < low:
                child, low = j, heap_d[j]
        if low >= d:
            break
        heap_d[i], heap_v[i] = low, heap_v[child]
        where[heap_v[i]] = i
        i = child
    heap_d[i], heap_v[i] = d, v
    where[v] = i
    return size


@nb.njit(cache=True, nogil=True)
def subtree_mask(parent, n, roots):
    """Nodes in the subtrees of ``roots`` (the roots included), from the parent array
    (``-1``: none), in one pass: each walk up stops at the first node already decided."""
    state = np.zeros(n, np.int8)  # 0 undecided, 1 below a root, 2 not
    for r in roots:
        state[r] = 1
    stack = np.empty(n, np.int64)
    for i in range(n):
        k = 0
        x = i
        while x >= 0 and state[x] == 0 and k < n:
            stack[k] = x
            k += 1
            x = parent[x]
        verdict = state[x] if x >= 0 and state[x] != 0 else 2
        for m in range(k):
            state[stack[m]] = verdict
    return state == 1


@dataclass(eq=False)
class _Structure:
    """The Dijkstra's view of the graph: rows grouped by their goal side ``u`` (node
    ``u``'s rows at ``indptr[u] .. indptr[u + 1]``), each row's other end (``tails``),
    its cost in the same order, the table row at each position (``rows``) and where each
    row of the table sits (``position``, -1: not in it)."""

    n: int
    indptr: NDArray
    tails: NDArray
    cost: NDArray[np.float64]
    rows: NDArray[np.int64]
    position: NDArray[np.int64]
    _out: tuple[NDArray, NDArray, NDArray] | None = None  # see out_edges

    def out_edges(self) -> tuple[NDArray, NDArray, NDArray]:
        """The rows grouped by their start (``_transpose``; made on first use)."""
        if self._out is None:
            self._out = _transpose(self.indptr, self.tails, self.n)
        return self._out

    @classmethod
    def build(cls, rows: NDArray[np.int64], u: NDArray, v: NDArray, cost: NDArray,
              n: int, m: int) -> _Structure:  # fmt: skip
        order, indptr = _bucket(u[rows], n)
        rows = rows[order]
        position = np.full(m, -1, dtype=np.int64)
        position[rows] = np.arange(len(rows))
        index = np.int32 if max(n, len(rows)) < 2**31 else np.int64  # less to read
        return cls(n, indptr.astype(index), v[rows].astype(index), cost[rows], rows, position)

    def set_cost(self, rows: NDArray[np.int64], values: NDArray[np.float64]) -> None:
        k = self.position[rows]
        inside = k >= 0
        self.cost[k[inside]] = values[inside]


class EdgeTable:
    """Edges ``(v, u)`` as rows: ends, costs, blocker counts; dead rows are reused.

    Attributes (arrays over rows ``0 .. m-1``): ``v``, ``u`` (int64 node ids), ``base``
    (finite cost from the space), ``cost`` (current: inf while blocked, and for dead
    rows; read-only, written through :meth:`set_cost`), ``length`` (key-space length,
    for culling), ``blockers`` (disc obstacles touching the edge), ``sensitive`` (cost
    involves people), ``pending`` (``base`` is only a lower bound of the cost, not yet
    computed: :mod:`crowdplan.planners.rrtx.lazy`), ``live``, and ``ends``
    (x_v, y_v, x_u, y_u: the motion's projection on the floor, NaN for the virtual
    root's edges).
    """

    _COLUMNS = (
        ("v", np.int64, -1),
        ("u", np.int64, -1),
        ("base", np.float64, np.nan),
        ("_cost", np.float64, np.nan),
        ("length", np.float64, np.nan),
        ("blockers", np.int64, 0),
        ("sensitive", np.bool_, False),
        ("pending", np.bool_, False),
        ("live", np.bool_, False),
        ("fresh", np.bool_, False),  # added since the grid was built: in the tail
    )

    v: NDArray[np.int64]
    u: NDArray[np.int64]
    base: NDArray[np.float64]
    _cost: NDArray[np.float64]
    length: NDArray[np.float64]
    blockers: NDArray[np.int64]
    sensitive: NDArray[np.bool_]
    pending: NDArray[np.bool_]
    live: NDArray[np.bool_]
    fresh: NDArray[np.bool_]
    ends: NDArray[np.float64]

    # Rows are indexed in classes by length (quantiles of the half-lengths), each with its
    # own grid: a disc's window widens by the longest half-length of a class, so short
    # edges (most of a grown tree) are not scanned as widely as the few long early ones.
    _CLASS_QUANTILES = (0.5, 0.9)
    _MIN_CELL = 0.25

    def __init__(self, capacity: int = 1024) -> None:
        for name, dtype, fill in self._COLUMNS:
            setattr(self, name, np.full(capacity, fill, dtype=dtype))
        self.ends = np.full((capacity, 4), np.nan)
        self._counts = np.zeros(capacity, np.int64)  # disc_changes' scratch
        self._seen = np.zeros(capacity, np.bool_)
        self.m = 0  # rows ever used
        self.n_live = 0
        self._free: list[int] = []
        self._tail: list[int] = []
        # One grid per length class: (rows, their ends, start, nx, ny, x0, y0, cell, pad).
        self._grids: list[tuple] | None = None
        self._indexed = 0
        self._structure: _Structure | None = None  # dropped when an edge is added

    def _grow(self, need: int) -> None:
        cap = len(self.v)
        while cap < need:
            cap *= 2
        if cap == len(self.v):
            return
        for name, dtype, fill in self._COLUMNS:
            old = getattr(self, name)
            new = np.full(cap, fill, dtype=dtype)
            new[: len(old)] = old
            setattr(self, name, new)
        ends = np.full((cap, 4), np.nan)
        ends[: len(self.ends)] = self.ends
        self.ends = ends
        self._counts = np.zeros(cap, np.int64)
        self._seen = np.zeros(cap, np.bool_)

    def add(
        self,
        v: ArrayLike,
        u: ArrayLike,
        base: ArrayLike,
        length: ArrayLike,
        sensitive: ArrayLike,
        a_xy: NDArray[np.float64],
        b_xy: NDArray[np.float64],
    ) -> NDArray[np.int64]:
        """Store edges (unblocked: ``cost = base``); returns their rows."""
        k = len(np.atleast_1d(v))
        reuse = [self._free.pop() for _ in range(min(k, len(self._free)))]
        rows = np.array(reuse + list(range(self.m, self.m + k - len(reuse))), dtype=np.int64)
        self.m += k - len(reuse)
        self._grow(self.m)
        self.v[rows], self.u[rows] = v, u
        self._structure = None  # the graph changes
        self.base[rows] = self._cost[rows] = base
        self.length[rows], self.sensitive[rows] = length, sensitive
        self.pending[rows] = False
        self.blockers[rows] = 0
        self.live[rows] = True
        self.ends[rows, :2], self.ends[rows, 2:] = a_xy, b_xy
        new = rows[~self.fresh[rows]]
        self.fresh[new] = True
        self._tail.extend(new.tolist())
        self.n_live += k
        return rows

    def drop(self, rows: ArrayLike) -> None:
        """Delete edges; their rows are reused by later additions."""
        rows = np.asarray(rows, dtype=np.int64).reshape(-1)
        self.live[rows] = False
        self.pending[rows] = False
        self.set_cost(rows, np.inf)  # so the Dijkstra need not read the live flags
        self.n_live -= len(rows)
        self._free.extend(rows.tolist())

    @property
    def cost(self) -> NDArray[np.float64]:
        """The current costs (a read-only view: :meth:`set_cost` writes them)."""
        view = self._cost.view()
        view.flags.writeable = False
        return view

    def set_cost(self, rows: ArrayLike, values: ArrayLike) -> None:
        """Set the current costs of ``rows`` (and the Dijkstra's copy of them)."""
        rows = np.asarray(rows, dtype=np.int64).reshape(-1)
        self._cost[rows] = values
        if self._structure is not None:
            self._structure.set_cost(rows, self._cost[rows])

    def defer(self, rows: NDArray[np.int64], bounds: NDArray[np.float64]) -> None:
        """Costs of ``rows`` not computed yet: store the lower ``bounds`` as their base (and
        current cost, where unblocked) and mark them pending (and sensitive, so that the
        next refresh takes them again)."""
        self.pending[rows] = self.sensitive[rows] = True
        self._store(rows, bounds)

    def store_exact(
        self,
        rows: NDArray[np.int64],
        costs: NDArray[np.float64],
        sensitive: NDArray[np.bool_] | None = None,
    ) -> None:
        """Exact costs of ``rows`` (base, and current where unblocked); no longer pending.
        ``sensitive``: whether people are part of each (None: left as it is)."""
        self.pending[rows] = False
        if sensitive is not None:
            self.sensitive[rows] = sensitive
        self._store(rows, costs)

    def _store(self, rows: NDArray[np.int64], costs: NDArray[np.float64]) -> None:
        self.base[rows] = costs
        free = self.blockers[rows] == 0
        self.set_cost(rows[free], costs[free])

    @property
    def n_pending(self) -> int:
        """How many stored edges are pending."""
        return int(np.count_nonzero(self.pending[: self.m]))

    def shortest_paths(self, n: int, root: int) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """Cost-to-root of nodes ``0 .. n-1`` over the stored edges (a Dijkstra from
        ``root`` against the edges' direction), and each node's next node on its shortest
        path (-1: the root, or no path; unreachable: inf). Blocked edges (cost inf) are
        never taken; zero-cost edges are. The graph's structure is kept until an edge is
        added (or ``n`` changes)."""
        st = self.structure(n)
        return _dijkstra_to_root(st.indptr, st.tails, st.cost, n, root)

    def repair_paths(
        self,
        dist: NDArray[np.float64],
        succ: NDArray[np.int64],
        lost: NDArray[np.bool_],
        cheaper: NDArray[np.int64],
    ) -> NDArray[np.bool_]:
        """Bring ``dist``/``succ`` (cost-to-root and next node of nodes ``0 .. n-1``, as
        :meth:`shortest_paths` returns them) up to date in place after costs changed: they
        were exact before the batch; ``lost`` marks the nodes whose path it blocked (here
        set to inf and -1 first), ``cheaper`` holds the rows whose cost fell. The result equals
        :meth:`shortest_paths`' (ties may take another successor), at the cost of the
        part of the graph that changed; returns the mask of nodes that changed."""
        n = len(dist)
        dist[lost], succ[lost] = np.inf, -1
        st = self.structure(n)
        cheaper = np.asarray(cheaper, dtype=np.int64).reshape(-1)
        offers = np.stack([self.v[cheaper], self.u[cheaper]], axis=1)
        return _repair_to_root(st.indptr, st.tails, st.cost, *st.out_edges(), dist, succ,
                               lost, offers, self._cost[cheaper])  # fmt: skip

    def structure(self, n: int) -> _Structure:
        """The Dijkstra's view of the stored edges over nodes ``0 .. n-1`` (kept until an
        edge is added, or ``n`` changes; costs kept in step by :meth:`set_cost`)."""
        if self._structure is None or self._structure.n != n:
            self._structure = _Structure.build(self.live_rows(), self.u, self.v, self._cost,
                                               n, self.m)  # fmt: skip
        return self._structure

    def live_rows(self) -> NDArray[np.int64]:
        """The rows of the stored edges, ascending."""
        return np.flatnonzero(self.live[: self.m])

    def count_hits(
        self, rows: NDArray[np.int64], centres: NDArray[np.float64], reach: NDArray[np.float64]
    ) -> NDArray[np.int64]:
        """How many of the discs (centres (k, 2), reach = obstacle + robot radius) touch each
        of ``rows``."""
        return _touching(self.ends[rows], centres, reach)

    def disc_changes(
        self,
        old: NDArray[np.float64],
        old_reach: NDArray[np.float64],
        new: NDArray[np.float64],
        new_reach: NDArray[np.float64],
    ) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """For discs moving from ``old`` to ``new`` (centres (k, 2), reach = obstacle plus
        robot radius, <= 0 for no disc on that side): the live rows whose number of
        touching discs changes (ascending) and the change, the discs only the new position
        touches minus those only the old touches (an added disc: old reach -1; a removed
        one: new reach -1). One pass over the candidates of both discs; the same test as
        :meth:`count_hits`."""
        none = np.zeros(0, np.int64)
        if not len(new):
            return none, none
        if self._grids is None or len(self._tail) > max(1024, self._indexed // 4):
            self._build_grids()
        assert self._grids is not None
        args = (_as_xy(old), np.asarray(old_reach, float), _as_xy(new),
                np.asarray(new_reach, float))  # fmt: skip
        tail = np.array(self._tail, dtype=np.int64)
        counts, seen = self._counts, self._seen  # all zero between calls
        touched, n_touched = np.empty(self.m, np.int64), np.zeros(1, np.int64)
        for grid in self._grids:
            _grid_changes(self.ends, self.live, *grid, self.fresh, tail, *args, counts, seen,
                          touched, n_touched)  # fmt: skip
            tail = tail[:0]  # the unindexed rows once
        rows = np.sort(touched[: n_touched[0]])
        change = counts[rows]
        counts[rows], seen[rows] = 0, False
        moved = change != 0
        return rows[moved], change[moved]

    def _build_grids(self) -> None:
        rows = self.live_rows()
        ends = self.ends[rows]
        ok = np.isfinite(ends).all(axis=1)  # the virtual root's edges touch nothing
        rows, ends = rows[ok], ends[ok]
        self.fresh[: self.m] = False
        self._tail = []
        self._indexed = len(rows)
        half = 0.5 * np.hypot(ends[:, 2] - ends[:, 0], ends[:, 3] - ends[:, 1])
        if not len(rows):
            self._grids = []
            return
        bounds = np.quantile(half, self._CLASS_QUANTILES)
        cls = np.searchsorted(bounds, half)  # class k: half-lengths up to bounds[k]
        self._grids = [
            self._grid(rows[cls == k], ends[cls == k], half[cls == k])
            for k in range(len(bounds) + 1)
            if np.any(cls == k)
        ]

    def _grid(self, rows: NDArray[np.int64], ends: NDArray, half: NDArray) -> tuple:
        """A uniform grid over the rows' midpoints, cells the class's longest half-edge wide;
        the two directions of a segment (edges (v, u) and (u, v): the plane) share one
        entry, so its geometry is tested once."""
        rows, twin, ends, half = self._pair_twins(rows, ends, half)
        # Every point of a segment is within its half-length of its midpoint.
        pad = float(half.max()) * (1 + 1e-9) + 1e-12
        cell = max(pad, self._MIN_CELL)  # half-edge cells: 10-15% faster than whole-edge
        mid = 0.5 * (ends[:, :2] + ends[:, 2:])
        lo = mid.min(axis=0)
        nx, ny = (np.floor((mid.max(axis=0) - lo) / cell).astype(np.int64) + 1).tolist()
        ij = np.minimum(np.floor((mid - lo) / cell).astype(np.int64), [nx - 1, ny - 1])
        order, start = _bucket(ij[:, 1] * nx + ij[:, 0], nx * ny)
        rows, twin = rows[order], twin[order]
        return (rows, twin, self.ends[rows], start, nx, ny, float(lo[0]), float(lo[1]), cell,
                pad)  # fmt: skip

    def _pair_twins(
        self, rows: NDArray[np.int64], ends: NDArray, half: NDArray
    ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray, NDArray]:
        """One entry per segment: every row, except that of an edge and its reverse (the
        first two rows of a node pair, if they are the same segment either way round) only
        the first stays, with the other's row as its twin (-1: none)."""
        a, b = np.minimum(self.v[rows], self.u[rows]), np.maximum(self.v[rows], self.u[rows])
        order = np.lexsort((rows, b, a))
        a, b = a[order], b[order]
        first = np.flatnonzero(np.r_[True, (a[1:-1] != a[:-2]) | (b[1:-1] != b[:-2])]
                               & (a[1:] == a[:-1]) & (b[1:] == b[:-1]))  # fmt: skip
        p, q = order[first], order[first + 1]
        same = np.all(ends[p] == ends[q][:, [2, 3, 0, 1]], axis=1)  # always, in the plane
        p, q = p[same], q[same]
        twin = np.full(len(rows), -1, dtype=np.int64)
        twin[p] = rows[q]
        keep = np.ones(len(rows), dtype=bool)
        keep[q] = False
        return rows[keep], twin[keep], ends[keep], half[keep]


def _as_xy(centres: ArrayLike) -> NDArray[np.float64]:
    return np.ascontiguousarray(np.asarray(centres, dtype=float)[:, :2])
