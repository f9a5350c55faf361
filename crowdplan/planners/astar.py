"""Grid A*: 8-connected, octile heuristic, no corner cutting, optional cost layer.

The search runs on the grid inflated for the robot (:meth:`Problem.blocked`)
as a compiled numba kernel.  Nodes are the free cells; a diagonal step is
allowed only when both cardinal cells beside it are free (no corner cutting,
the MovingAI rule).  With ``step`` 1 or ``sqrt(2)``, ``resolution`` the cell
size in metres and ``c >= 0`` the optional cost layer (extra cost per metre)::

    cost(u -> v) = step * resolution * (1 + 0.5 * (c[u] + c[v]))

the exact line integral of the piecewise-constant field along the step between
the two cell centres; every edge costs at least its length, so the octile
distance is an admissible, consistent heuristic and the returned cost is
optimal (to a relative 2**-40 from the heap's rounded keys).

:class:`AStar` returns the exact start and goal as the first and last poses and
the cell centres in between; ``result.cost`` is the cost of the cell path the
search minimised (``length``, ``crowd``, ``total``).  With ``shortcut=True`` the
path is straightened greedily by line of sight (:func:`shortcut_path`): a vertex
goes only if the new segment is collision-free under
:class:`crowdplan.maps.collision.DiscChecker` and costs no more.  The kernel
keeps a per-thread workspace of ``12 * (H + 2) * (W + 2)`` bytes plus its heap
across queries (:func:`clear_workspace` releases it); a read-only mask that
owns its data is loaded once.  The graph, the cost, the kernel's data layout
and its speed against peers: ``docs/design/grid-astar.md``.
"""

from __future__ import annotations

import threading
import time
import weakref
from dataclasses import dataclass
from typing import Literal

import numba as nb
import numpy as np
from numpy.typing import NDArray

from crowdplan.core import InvalidArgument, NoValidPathFound, PlannerTimedOut
from crowdplan.core.fields import integer, one_of, validate
from crowdplan.costmaps.edge_kernels import SQRT2, diagonal_step, straight_step
from crowdplan.maps.collision import DiscChecker
from crowdplan.maps.grid import OccupancyGrid, UnknownPolicy
from crowdplan.maps.traversal import segment_integrals
from crowdplan.planners.base import (
    CostBreakdown,
    PlanResult,
    PlanStats,
    Problem,
    register_planner,
)

__all__ = [
    "AStar",
    "AStarConfig",
    "GridPath",
    "astar_grid",
    "clear_workspace",
    "path_cost_parts",
    "shortcut_path",
]


TieBreak = Literal["max_g", "min_g"]

# Per-cell state word of the workspace: bits 0-2 the direction (0..7) in which
# the cell was reached, bit 3 "closed", bit 4 "blocked" (set from the mask,
# kept across queries), bits 5-31 the tag of the query that last touched the
# cell. A cell whose tag is not the current query's is unvisited, whatever its
# low bits say, so nothing is reset between queries.
_DIR_MASK = 7
_CLOSED_BIT = 8
_BLOCKED_BIT = 16
_TAG_SHIFT = 5
_MAX_TAG = (1 << (32 - _TAG_SHIFT)) - 1

# Heap keys are uint64: the bits of f >= 0 (whose order as integers is their
# order as floats) with the lowest _TIE_BITS mantissa bits replaced by a tie
# key. Dropping those bits makes values of f that differ only by rounding
# (the same length summed in another order) compare equal, so the tie key
# decides; the price is that f is compared to 2**-40 relative precision, and
# the search reopens a closed cell if it later finds a shorter way to it,
# which keeps the result within that precision of the optimum (see _search).
_TIE_BITS = 12
_TIE_MAX = (1 << _TIE_BITS) - 1

# Status codes returned by the kernel.
_FOUND = 0
_UNREACHABLE = 1
_BUDGET = 2
_HEAP_FULL = 3

# Neighbour order: E, W, N, S, NE, NW, SE, SW.
_DX = np.array([1, -1, 0, 0, 1, -1, 1, -1], dtype=np.int64)
_DY = np.array([0, 0, 1, -1, 1, 1, -1, -1], dtype=np.int64)


# ---------------------------------------------------------------- the kernel
# Array indices in the kernels are unsigned (np.uint64): numba then skips the
# negative-index wraparound test it adds to every signed index, which is a
# measurable share of the inner loop. Unsigned arithmetic wraps, so
# "u - wp" is written with offsets that are themselves uint64.
_U0 = np.uint64(0)
_U1 = np.uint64(1)
_U2 = np.uint64(2)
_U3 = np.uint64(3)
_U7 = np.uint64(7)
_U8 = np.uint64(8)


@nb.njit(cache=True, inline="always")
def _heap_push(keys, nodes, n, key, node):  # pragma: no cover - compiled
    """Insert (key, node) into the 8-ary heap of size n (room already made)."""
    i = n
    while i > _U0:
        p = (i - _U1) >> _U3
        pk = keys[p]
        if pk <= key:
            break
        keys[i] = pk
        nodes[i] = nodes[p]
        i = p
    keys[i] = key
    nodes[i] = node


@nb.njit(cache=True, inline="always")
def _heap_pop(keys, nodes, n):  # pragma: no cover - compiled
    """Remove the root of the 8-ary heap of size n > 0 (the caller has read it).

    Floyd's variant: move the hole down to a leaf along the smallest
    children, then sift the last entry up from there; the last entry usually
    belongs near the bottom, so this saves comparisons. An 8-ary heap is a
    third as deep as a binary one and the eight keys of a node's children
    share one cache line (measured: pops were half the time with a binary heap).
    """
    n -= _U1
    key = keys[n]
    node = nodes[n]
    i = _U0
    c = _U1
    while c < n:
        # smallest of the (up to) eight children c .. c + 7
        m = c
        mk = keys[c]
        if c + _U7 < n:
            j = c + _U1
            while j < c + _U8:
                kj = keys[j]
                if kj < mk:
                    mk = kj
                    m = j
                j += _U1
        else:
            j = c + _U1
            while j < n:
                if keys[j] < mk:
                    mk = keys[j]
                    m = j
                j += _U1
        keys[i] = keys[m]
        nodes[i] = nodes[m]
        i = m
        c = (i << _U3) + _U1
    _heap_push(keys, nodes, i, key, node)  # sift the last entry up from the hole


@nb.njit(cache=True, inline="always")
def _key(f, h, tie_scale, tie_flip):  # pragma: no cover - compiled
    """Heap key of a node with f = g + h (both >= 0): see _TIE_BITS.

    The tie key is h scaled so that the start's h maps to _TIE_MAX (clipped
    above): among equal f, a smaller h, i.e. a deeper node, pops first.
    """
    fbits = np.float64(f).view(np.uint64)
    tie = np.uint64(np.int64(min(h * tie_scale, _TIE_MAX))) ^ tie_flip  # via int64: cheaper
    return (fbits & ~np.uint64(_TIE_MAX)) | tie


@nb.njit(cache=True, inline="always")
def _octile(dx, dy):  # pragma: no cover - compiled
    ax = abs(dx)
    ay = abs(dy)
    return max(ax, ay) + (SQRT2 - 1.0) * min(ax, ay)


@nb.njit(cache=True, inline="always")
def _relax(
    state, gs, ck, cn, m, v, ng, hx, hy, open_tag, tag, k, tie_scale, tie_flip
):  # pragma: no cover
    """Offer free cell v at cost ng, offset (hx, hy) from the goal; return the child count.

    An improved cell is opened and its (key, node) appended to the child
    buffer ``ck``/``cn`` at ``m``; _search files the buffer after the
    expansion.
    """
    sv = state[v]
    if (sv >> _TAG_SHIFT) == tag and ng >= gs[v]:
        return m
    gs[v] = ng
    state[v] = open_tag | np.uint32(k)
    hv = _octile(hx, hy)
    ck[m] = _key(ng + hv, hv, tie_scale, tie_flip)
    cn[m] = np.uint32(v)
    return m + _U1


@nb.njit(cache=True)
def _search(
    state,
    gs,
    keys,
    nodes,
    n,
    expansions,
    wp,
    start,
    goal,
    cost,
    has_cost,
    w,
    tag,
    invert_tie,
    max_expansions,
):  # pragma: no cover - compiled
    """A* on the padded flat grid of row length ``wp``.

    ``state`` and ``gs`` are the workspace (``gs`` valid where the tag of
    ``state`` is ``tag``); ``keys``/``nodes`` the heap arrays; ``start`` and
    ``goal`` padded flat indices; ``cost`` the unpadded flat cost layer of row
    length ``w``, read only if ``has_cost``.

    A popped cell is closed and expanded; a stale heap entry of a closed cell
    is skipped; a cell is (re)opened whenever a strictly smaller g reaches it,
    closed or not. With a consistent heuristic and exact keys no closed cell
    is ever reopened; with keys rounded to 2**-40 relative (see _TIE_BITS) a
    rare reopening makes the goal's g optimal to that precision: when the goal
    pops, some open cell on an optimal path carries its optimal g and an
    f <= the optimum, and the goal's key is no greater than that cell's.

    The children of an expansion are collected in a buffer and filed after
    it: the one with the smallest key, if that key is below the heap's
    smallest (the heap's next pop), goes into a one-entry slot that the next
    iteration takes instead of popping the heap; the others are pushed. The
    expansion order is the one the heap alone would give (up to equal keys).

    ``n`` is the heap size to resume from (0: start afresh) and
    ``expansions`` the count so far. Returns (status, cost of the goal,
    expansions, heap size); the status _HEAP_FULL asks the caller to grow the
    heap arrays and call again with the returned size and count (checked
    before each expansion, which pushes at most 8 entries; a cell held in the
    slot is pushed back into the heap first, so nothing is lost).
    """
    tag = np.uint32(tag)
    open_tag = np.uint32(tag << _TAG_SHIFT)
    closed_key = np.uint32((tag << 2) | 1)  # state >> 3 of a closed cell of this query
    blocked_bit = np.uint32(_BLOCKED_BIT)
    closed_bit = np.uint32(_CLOSED_BIT)
    inv_wp = 1.0 / wp
    uwp = np.uint64(wp)
    uw = np.uint64(w)
    ugoal = np.uint64(goal)
    gy = int((goal + 0.5) * inv_wp)
    gx = goal - gy * wp
    tie_flip = np.uint64(_TIE_MAX) if invert_tie else np.uint64(0)
    cap = np.uint64(keys.size - 9)
    sy = int((start + 0.5) * inv_wp)
    h_start = _octile(start - sy * wp - gx, sy - gy)
    tie_scale = _TIE_MAX / max(h_start, 1.0)

    n = np.uint64(n)
    if n == _U0:
        u = np.uint64(start)
        gs[u] = 0.0
        state[u] = (state[u] & blocked_bit) | open_tag
        keys[0] = _key(h_start, 0.0, tie_scale, tie_flip)
        nodes[0] = np.uint32(start)
        n = _U1
    ck = np.empty(8, np.uint64)
    cn = np.empty(8, np.uint32)
    has_slot = False
    slot_key = _U0
    slot_node = np.uint32(0)
    while True:
        if n > cap:
            if has_slot:  # room: n <= cap + 8 < keys.size
                _heap_push(keys, nodes, n, slot_key, slot_node)
                n += _U1
            return _HEAP_FULL, 0.0, expansions, n
        if has_slot:
            u = np.uint64(slot_node)
            has_slot = False
        elif n > _U0:
            u = np.uint64(nodes[0])
            _heap_pop(keys, nodes, n)
            n -= _U1
        else:
            break
        su = state[u]
        if (su >> 3) == closed_key:
            continue  # a stale entry: u was closed with a smaller g
        state[u] = su | closed_bit
        expansions += 1
        if u == ugoal:
            return _FOUND, gs[u], expansions, n
        if expansions >= max_expansions:
            return _BUDGET, gs[u], expansions, n
        gu = gs[u]
        iu = np.int64(u)
        uy = int((iu + 0.5) * inv_wp)  # exact: the fraction is >= 0.5 / wp from an integer
        ux = iu - uy * wp
        rx = ux - gx
        ry = uy - gy
        cu = 0.0
        ci = _U0
        if has_cost:
            ci = np.uint64((uy - 1) * w + (ux - 1))
            cu = cost[ci]
        fe = (state[u + _U1] & blocked_bit) == 0
        fw = (state[u - _U1] & blocked_bit) == 0
        fn = (state[u + uwp] & blocked_bit) == 0
        fs = (state[u - uwp] & blocked_bit) == 0
        d1 = gu + 1.0
        d2 = gu + SQRT2
        m = _U0
        if fe:
            v = u + _U1
            ng = straight_step(gu, cu, cost[ci + _U1]) if has_cost else d1
            m = _relax(
                state, gs, ck, cn, m, v, ng, rx + 1, ry, open_tag, tag, 0, tie_scale, tie_flip
            )
        if fw:
            v = u - _U1
            ng = straight_step(gu, cu, cost[ci - _U1]) if has_cost else d1
            m = _relax(
                state, gs, ck, cn, m, v, ng, rx - 1, ry, open_tag, tag, 1, tie_scale, tie_flip
            )
        if fn:
            v = u + uwp
            ng = straight_step(gu, cu, cost[ci + uw]) if has_cost else d1
            m = _relax(
                state, gs, ck, cn, m, v, ng, rx, ry + 1, open_tag, tag, 2, tie_scale, tie_flip
            )
            if fe:
                v = u + uwp + _U1
                if (state[v] & blocked_bit) == 0:
                    if has_cost:
                        ng = diagonal_step(gu, cu, cost[ci + uw + _U1])
                    else:
                        ng = d2
                    m = _relax(
                        state,
                        gs,
                        ck,
                        cn,
                        m,
                        v,
                        ng,
                        rx + 1,
                        ry + 1,
                        open_tag,
                        tag,
                        4,
                        tie_scale,
                        tie_flip,
                    )
            if fw:
                v = u + uwp - _U1
                if (state[v] & blocked_bit) == 0:
                    if has_cost:
                        ng = diagonal_step(gu, cu, cost[ci + uw - _U1])
                    else:
                        ng = d2
                    m = _relax(
                        state,
                        gs,
                        ck,
                        cn,
                        m,
                        v,
                        ng,
                        rx - 1,
                        ry + 1,
                        open_tag,
                        tag,
                        5,
                        tie_scale,
                        tie_flip,
                    )
        if fs:
            v = u - uwp
            ng = straight_step(gu, cu, cost[ci - uw]) if has_cost else d1
            m = _relax(
                state, gs, ck, cn, m, v, ng, rx, ry - 1, open_tag, tag, 3, tie_scale, tie_flip
            )
            if fe:
                v = u - uwp + _U1
                if (state[v] & blocked_bit) == 0:
                    if has_cost:
                        ng = diagonal_step(gu, cu, cost[ci - uw + _U1])
                    else:
                        ng = d2
                    m = _relax(
                        state,
                        gs,
                        ck,
                        cn,
                        m,
                        v,
                        ng,
                        rx + 1,
                        ry - 1,
                        open_tag,
                        tag,
                        6,
                        tie_scale,
                        tie_flip,
                    )
            if fw:
                v = u - uwp - _U1
                if (state[v] & blocked_bit) == 0:
                    if has_cost:
                        ng = diagonal_step(gu, cu, cost[ci - uw - _U1])
                    else:
                        ng = d2
                    m = _relax(
                        state,
                        gs,
                        ck,
                        cn,
                        m,
                        v,
                        ng,
                        rx - 1,
                        ry - 1,
                        open_tag,
                        tag,
                        7,
                        tie_scale,
                        tie_flip,
                    )
        # File the children. One whose key is below every heap key would be
        # the next pop: keep the smallest such in the slot, past the heap.
        if m > _U0:
            bound = keys[0] if n > _U0 else ~_U0
            best = m
            for i in range(m):
                if ck[i] < bound:
                    bound = ck[i]
                    best = i
            for i in range(m):
                if i != best:
                    _heap_push(keys, nodes, n, ck[i], cn[i])
                    n += _U1
            if best < m:
                has_slot = True
                slot_key = ck[best]
                slot_node = cn[best]
    return _UNREACHABLE, np.inf, expansions, n


@nb.njit(cache=True)
def _trace(state, start, goal, wp):  # pragma: no cover - compiled
    """Padded flat indices of the path from start to goal, following the directions."""
    n = 1
    u = goal
    while u != start:
        k = state[u] & _DIR_MASK
        u -= _DX[k] + _DY[k] * wp
        n += 1
    out = np.empty(n, np.int64)
    u = goal
    for i in range(n - 1, -1, -1):
        out[i] = u
        if i > 0:
            k = state[u] & _DIR_MASK
            u -= _DX[k] + _DY[k] * wp
    return out


@nb.njit(cache=True)
def _load_mask(state, blocked, wp):  # pragma: no cover - compiled
    """Write the padded mask into the blocked bits of ``state`` and clear every tag."""
    h, w = blocked.shape
    hp = h + 2
    for i in range(hp * wp):
        state[i] = _BLOCKED_BIT
    for iy in range(h):
        row = (iy + 1) * wp + 1
        for ix in range(w):
            if not blocked[iy, ix]:
                state[row + ix] = 0


# ------------------------------------------------------------- the workspace
class _Workspace(threading.local):
    """Per-thread arrays reused across queries (see the module docstring)."""

    def __init__(self) -> None:
        self.gs = np.empty(0, np.float64)
        self.state = np.zeros(0, np.uint32)
        self.keys = np.empty(1 << 12, np.uint64)
        self.nodes = np.empty(1 << 12, np.uint32)
        self.tag = 0
        self.shape: tuple[int, int] = (0, 0)
        self.mask_ref: weakref.ref | None = None

    def grow_heap(self) -> None:
        """Double the heap arrays, keeping their contents."""
        self.keys = np.concatenate([self.keys, np.empty_like(self.keys)])
        self.nodes = np.concatenate([self.nodes, np.empty_like(self.nodes)])

    def prepare(self, blocked: NDArray[np.bool_]) -> int:
        """Load ``blocked`` (unless it is the mask already loaded) and return a fresh tag."""
        h, w = blocked.shape
        size = (h + 2) * (w + 2)
        loaded = self.mask_ref() if self.mask_ref is not None else None
        same = loaded is blocked and self.shape == (h, w) and _immutable(blocked)
        if not same or self.tag >= _MAX_TAG:
            if self.state.size != size:
                self.state = np.empty(size, np.uint32)
                self.gs = np.empty(size, np.float64)
            _load_mask(self.state, _readonly(np.ascontiguousarray(blocked)), w + 2)
            self.shape = (h, w)
            self.tag = 0
            self.mask_ref = weakref.ref(blocked) if _immutable(blocked) else None
        self.tag += 1
        return self.tag


def _readonly(a: NDArray) -> NDArray:
    """A read-only view, so the kernels see one array type (one compilation)."""
    view = a.view()
    view.setflags(write=False)
    return view


def _immutable(a: NDArray[np.bool_]) -> bool:
    """Whether no one can change ``a`` in place (a read-only array owning its data)."""
    return not a.flags.writeable and a.flags.owndata


_WORKSPACE = _Workspace()


def clear_workspace() -> None:
    """Release the arrays the calling thread keeps between A* queries.

    Examples
    --------
    >>> clear_workspace()
    """
    _WORKSPACE.__init__()


# ------------------------------------------------------------ the grid search
@dataclass(frozen=True)
class GridPath:
    """A cell path found by :func:`astar_grid`.

    ``cells`` is (K, 2) of ``(ix, iy)`` from start to goal; ``cost`` the total
    edge cost in cell units (multiply by the resolution for metres);
    ``length`` its length part (cells); ``expansions`` the number of cells
    the search closed.
    """

    cells: NDArray[np.int64]
    cost: float
    length: float
    expansions: int


def astar_grid(
    blocked: NDArray[np.bool_],
    start: tuple[int, int],
    goal: tuple[int, int],
    cost: NDArray[np.float64] | None = None,
    tie_break: TieBreak = "max_g",
    max_expansions: int | None = None,
) -> GridPath | None:
    """Optimal 8-connected, no-corner-cutting path between two cells, or None.

    Parameters
    ----------
    blocked : ndarray of bool, shape (H, W)
        Cells the robot's centre may not occupy, ``blocked[iy, ix]``.
    start, goal : tuple of int
        Cells ``(ix, iy)``; both must be inside and free.
    cost : ndarray of float64, shape (H, W), optional
        Extra cost per cell length travelled through each cell, ``>= 0``.
    tie_break : {"max_g", "min_g"}
        Which node among equal ``f`` leaves the open list first.
    max_expansions : int, optional
        Stop with :class:`PlannerTimedOut` after closing this many cells.

    Returns
    -------
    GridPath or None
        None when the goal cannot be reached.

    Examples
    --------
    >>> import numpy as np
    >>> blocked = np.zeros((3, 3), bool); blocked[1, 1] = True
    >>> p = astar_grid(blocked, (0, 0), (2, 2))
    >>> p.cells.tolist(), p.cost
    ([[0, 0], [1, 0], [2, 0], [2, 1], [2, 2]], 4.0)
    """
    blocked = np.asarray(blocked)
    if blocked.ndim != 2 or blocked.dtype != np.bool_:
        raise InvalidArgument(
            f"blocked must be a 2-D bool array, got {blocked.dtype} {blocked.shape}"
        )
    h, w = blocked.shape
    if (h + 2) * (w + 2) >= 2**32:
        raise InvalidArgument(f"grid of {h} x {w} cells is too large for the A* kernel")
    for cell, what in ((start, "start"), (goal, "goal")):
        ix, iy = int(cell[0]), int(cell[1])
        if not (0 <= ix < w and 0 <= iy < h):
            raise InvalidArgument(f"{what} cell {tuple(cell)} is outside the {w} x {h} grid")
        if blocked[iy, ix]:
            raise InvalidArgument(f"{what} cell {tuple(cell)} is blocked")
    if tie_break not in ("max_g", "min_g"):
        raise InvalidArgument(f"tie_break must be 'max_g' or 'min_g', got {tie_break!r}")
    has_cost = cost is not None
    if has_cost:
        flat_cost = _readonly(np.ascontiguousarray(cost, dtype=np.float64).reshape(-1))
        if flat_cost.size != h * w:
            raise InvalidArgument(
                f"cost layer has shape {np.shape(cost)}, the grid {blocked.shape}"
            )
    else:
        flat_cost = _readonly(np.zeros(1, np.float64))
    budget = np.iinfo(np.int64).max if max_expansions is None else int(max_expansions)

    wp = w + 2
    ws = _WORKSPACE
    tag = ws.prepare(blocked)
    s = (int(start[1]) + 1) * wp + int(start[0]) + 1
    g = (int(goal[1]) + 1) * wp + int(goal[0]) + 1
    n, expansions = 0, 0
    while True:
        status, total, expansions, n = _search(
            ws.state, ws.gs, ws.keys, ws.nodes, n, expansions, wp, s, g, flat_cost, has_cost, w,
            tag, tie_break == "min_g", budget,
        )  # fmt: skip
        if status != _HEAP_FULL:
            break
        ws.grow_heap()
    if status == _UNREACHABLE:
        return None
    if status == _BUDGET:
        raise PlannerTimedOut(
            f"A* closed {expansions} cells (the budget) before reaching goal cell {tuple(goal)}"
        )
    flat = _trace(ws.state, s, g, wp)
    iy, ix = np.divmod(flat, wp)
    cells = np.column_stack([ix - 1, iy - 1])
    return GridPath(cells, float(total), path_cost_parts(cells)[0], int(expansions))


def path_cost_parts(
    cells: NDArray[np.int64], cost: NDArray[np.float64] | None = None
) -> tuple[float, float]:
    """Length and cost-layer part (cell units) of a cell path under the module's edge cost.

    Examples
    --------
    >>> import numpy as np
    >>> path_cost_parts(np.array([[0, 0], [1, 1], [2, 1]]))
    (2.414213562373095, 0.0)
    """
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    steps = np.where(np.abs(np.diff(cells, axis=0)).sum(axis=1) == 2, SQRT2, 1.0)
    length = float(steps.sum())
    if cost is None or len(cells) < 2:
        return length, 0.0
    c = np.asarray(cost, dtype=np.float64)[cells[:, 1], cells[:, 0]]
    return length, float((steps * 0.5 * (c[:-1] + c[1:])).sum())


# ------------------------------------------------------------- shortcutting
def shortcut_path(
    grid: OccupancyGrid,
    positions: NDArray[np.float64],
    radius: float = 0.0,
    unknown: UnknownPolicy = "occupied",
    cost: NDArray[np.float64] | None = None,
    cost_positions: NDArray[np.float64] | None = None,
    window: int = 32,
) -> NDArray[np.int64]:
    """Indices of the vertices a greedy line-of-sight pass keeps on a polyline.

    From each kept vertex ``i`` the pass jumps to the farthest vertex ``j``
    whose straight segment ``positions[i] -> positions[j]`` is collision-free
    for the disc (:class:`DiscChecker`, which counts every cell whose closed
    square the segment touches) and, with a ``cost`` layer, costs no more than
    the part of the polyline it replaces (costs measured on
    ``cost_positions``, default ``positions``). Candidates are checked in
    batches of ``window`` vertices; the batch is doubled and extended while its
    farthest candidate is still accepted. A segment of the input polyline is
    always kept as it is, so the pass never adds a collision and never raises
    the cost.

    Parameters
    ----------
    grid : OccupancyGrid
        The map.
    positions : ndarray, shape (K, 2)
        World coordinates of the vertices.
    radius : float
        Robot radius, metres.
    unknown : {"occupied", "free"}
        Policy for unknown cells.
    cost : ndarray, shape (H, W), optional
        Extra cost per metre in each cell.
    cost_positions : ndarray, shape (K, 2), optional
        Vertices on which costs are compared (e.g. the cell centres).
    window : int
        First batch size.

    Returns
    -------
    ndarray of int
        Increasing indices, starting with 0 and ending with ``K - 1``.

    Examples
    --------
    >>> import numpy as np
    >>> grid = OccupancyGrid(np.zeros((5, 5), np.int8), resolution=1.0)
    >>> pts = np.array([[0.5, 0.5], [1.5, 0.5], [2.5, 0.5], [2.5, 1.5]])
    >>> shortcut_path(grid, pts).tolist()
    [0, 3]
    """
    pts = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    k = len(pts)
    if k <= 2:
        return np.arange(k)
    checker = DiscChecker(grid, radius, unknown)
    cpts = pts if cost_positions is None else np.asarray(cost_positions, np.float64).reshape(-1, 2)
    uv = grid.world_to_grid(cpts) if cost is not None else None
    prefix = None
    if cost is not None:
        edge = _segment_costs(cost, uv[:-1], uv[1:])
        prefix = np.concatenate([[0.0], np.cumsum(edge)])
    keep = [0]
    i = 0
    while i < k - 1:
        best = i + 1  # the polyline's own segment: always kept
        lo, size = i + 2, max(1, int(window))
        while lo <= k - 1:
            js = np.arange(lo, min(k - 1, lo + size - 1) + 1)
            ok = checker.segments_free(np.repeat(pts[i : i + 1], len(js), axis=0), pts[js])
            if cost is not None and ok.any():
                straight = _segment_costs(cost, np.repeat(uv[i : i + 1], len(js), axis=0), uv[js])
                ok &= straight <= prefix[js] - prefix[i]
            if ok.any():
                best = int(js[ok][-1])
            if not ok[-1]:
                break
            lo, size = int(js[-1]) + 1, 2 * size
        keep.append(best)
        i = best
    return np.asarray(keep, dtype=np.int64)


def _segment_costs(
    cost: NDArray[np.float64], uv0: NDArray[np.float64], uv1: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Length plus cost integral of segments in grid coordinates, in cell units."""
    return np.hypot(*(uv1 - uv0).T) + segment_integrals(cost, uv0, uv1)


# ------------------------------------------------------------------ planner
@dataclass(frozen=True)
class AStarConfig:
    """Options of :class:`AStar`.

    Parameters
    ----------
    shortcut : bool
        Straighten the path by greedy line of sight (see :func:`shortcut_path`).
    tie_break : {"max_g", "min_g"}
        Among open cells of equal ``f``, expand the deepest (``"max_g"``, far
        fewer expansions on open maps) or the shallowest first. Either gives
        an optimal path; they may pick different paths of equal cost.
    shortcut_window : int
        First batch of candidate vertices per shortcut anchor.
    """

    shortcut: bool = False
    tie_break: TieBreak = one_of(TieBreak, default="max_g")
    shortcut_window: int = integer(32, ge=1)

    def __post_init__(self) -> None:
        validate(self)


@register_planner(
    "astar",
    AStarConfig,
    summary="Grid A*: 8-connected, octile, no corner cutting, optional cost layer and shortcut",
)
class AStar:
    """Optimal grid A* on the map inflated for the robot (see the module docstring).

    ``problem.max_iterations``, if set, caps the number of expanded cells
    (:class:`PlannerTimedOut` past it); ``problem.time_limit`` is not used,
    the search is not interruptible.

    Examples
    --------
    >>> import numpy as np
    >>> from crowdplan.planners.base import Problem
    >>> data = np.zeros((20, 20), np.int8); data[5:15, 10] = 100
    >>> grid = OccupancyGrid(data, resolution=0.1)
    >>> result = AStar().plan(Problem(grid, start=(0.25, 1.0), goal=(1.75, 1.0)))
    >>> result.positions[[0, -1]].tolist()
    [[0.25, 1.0], [1.75, 1.0]]
    >>> round(result.cost.length, 3)
    1.914
    """

    name = "astar"

    def __init__(self, config: AStarConfig | None = None) -> None:
        self.config = config if config is not None else AStarConfig()

    def plan(self, problem: Problem) -> PlanResult:
        """Solve ``problem``; raise a :class:`crowdplan.core.PlanningError` subclass if not."""
        t0 = time.perf_counter()
        problem.check_endpoints()
        grid = problem.grid
        start_xy, goal_xy = problem.start[:2], problem.goal[:2]
        s_cell, g_cell = grid.world_to_cell(np.vstack([start_xy, goal_xy]))
        found = astar_grid(
            problem.blocked(),
            (int(s_cell[0]), int(s_cell[1])),
            (int(g_cell[0]), int(g_cell[1])),
            problem.cost,
            self.config.tie_break,
            problem.max_iterations,
        )
        if found is None:
            raise NoValidPathFound(
                f"no path from start ({start_xy[0]:g}, {start_xy[1]:g}) to goal "
                f"({goal_xy[0]:g}, {goal_xy[1]:g}) on map {grid.name or 'unnamed'} for robot "
                f"radius {problem.robot_radius:g} m (unknown cells {problem.unknown})"
            )
        res = grid.resolution
        centres = grid.cell_to_world(found.cells)
        positions = np.vstack([start_xy, centres[1:-1], goal_xy])
        length, crowd = path_cost_parts(found.cells, problem.cost)
        total = found.cost
        n_cells = len(found.cells)
        if self.config.shortcut and n_cells > 2:
            keep = shortcut_path(
                grid, positions, problem.robot_radius, problem.unknown, problem.cost,
                centres, self.config.shortcut_window,
            )  # fmt: skip
            positions, kept_centres = positions[keep], centres[keep]
            length, crowd = self._polyline_cost(grid, kept_centres, problem.cost)
            total = length + crowd
        return PlanResult(
            positions=positions,
            cost=CostBreakdown(length=length * res, crowd=crowd * res, total=total * res),
            stats=PlanStats(
                planner=self.name,
                time_s=time.perf_counter() - t0,
                iterations=found.expansions,
                expansions=found.expansions,
                seed=problem.seed,
                extra={"path_cells": n_cells, "grid_cost": found.cost * res},
            ),
        )

    @staticmethod
    def _polyline_cost(
        grid: OccupancyGrid, centres: NDArray[np.float64], cost: NDArray[np.float64] | None
    ) -> tuple[float, float]:
        """Length and cost-layer part (cells) of a polyline through cell centres."""
        uv = grid.world_to_grid(centres)
        length = float(np.hypot(*np.diff(uv, axis=0).T).sum())
        if cost is None:
            return length, 0.0
        return length, float(segment_integrals(cost, uv[:-1], uv[1:]).sum())
