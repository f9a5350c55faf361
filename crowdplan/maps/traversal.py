"""Exact traversal of straight segments through a grid, as compiled kernels.

All functions work in *continuous grid coordinates* ``(u, v)``: cell ``(ix, iy)``
is the square ``[ix, ix + 1] x [iy, iy + 1]`` (use
:meth:`OccupancyGrid.world_to_grid` to get there from world metres). Lengths
are in cells; multiply by the resolution for metres.

Two views of a segment are offered:

* **touched cells** (supercover of closed squares): every cell whose closed
  square meets the segment, including cells met only at an edge or a corner.
  This is the conservative set used for collision checks; it is widened by a
  tiny ``eps`` so that rounding can only add cells, never drop them.
* **traversed cells with lengths** (Amanatides and Woo, 1987): the cells the
  segment passes through with the length inside each; lengths sum to the
  segment length. Computed from the sorted parameters at which the segment
  crosses grid lines, which handles exact corner crossings without special
  cases (a corner crossing contributes no zero-length cell). A segment lying
  exactly on a grid line is counted in the cell above (or right of) the line,
  the cell that ``floor`` gives for its points.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from crowdplan.core import InvalidArgument

__all__ = [
    "TILE",
    "segment_cell_sums",
    "segment_integral_scalar",
    "segment_integrals",
    "segments_touch_mask",
    "touched_cells",
    "traversed_cells",
    "uniform_tiles",
]

TOUCH_EPS = 1e-9


def _segments(uv0: ArrayLike, uv1: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    a = np.ascontiguousarray(np.asarray(uv0, dtype=np.float64).reshape(-1, 2))
    b = np.ascontiguousarray(np.asarray(uv1, dtype=np.float64).reshape(-1, 2))
    if a.shape != b.shape:
        raise InvalidArgument(f"segment start and end arrays differ in shape: {a.shape} {b.shape}")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise InvalidArgument("segment end points must be finite")
    return a, b


@nb.njit(cache=True, nogil=True)
def _touch_columns(u0, v0, u1, v1, eps):  # pragma: no cover - compiled
    """Yield (column, row_lo, row_hi) of the cells a closed segment touches."""
    umin, umax = min(u0, u1), max(u0, u1)
    c_lo = math.ceil(umin - eps) - 1
    c_hi = math.floor(umax + eps)
    du = u1 - u0
    n = c_hi - c_lo + 1
    out = np.empty((n, 3), np.int64)
    for k in range(n):
        c = c_lo + k
        if du == 0.0:
            va, vb = v0, v1
        else:
            # Part of the segment inside the widened strip [c - eps, c + 1 + eps].
            ta = (max(c - eps, umin) - u0) / du
            tb = (min(c + 1 + eps, umax) - u0) / du
            ta, tb = min(max(ta, 0.0), 1.0), min(max(tb, 0.0), 1.0)
            va, vb = v0 + ta * (v1 - v0), v0 + tb * (v1 - v0)
        out[k, 0] = c
        out[k, 1] = math.ceil(min(va, vb) - eps) - 1
        out[k, 2] = math.floor(max(va, vb) + eps)
    return out


@nb.njit(cache=True, nogil=True)
def _touch_mask_kernel(mask, a, b, eps, out):  # pragma: no cover - compiled
    h, w = mask.shape
    for i in range(a.shape[0]):
        cols = _touch_columns(a[i, 0], a[i, 1], b[i, 0], b[i, 1], eps)
        hit = False
        for k in range(cols.shape[0]):
            c = cols[k, 0]
            for r in range(cols[k, 1], cols[k, 2] + 1):
                if c < 0 or r < 0 or c >= w or r >= h or mask[r, c]:
                    hit = True
                    break
            if hit:
                break
        out[i] = hit


def segments_touch_mask(
    mask: NDArray[np.bool_], uv0: ArrayLike, uv1: ArrayLike, eps: float = TOUCH_EPS
) -> NDArray[np.bool_]:
    """For each segment, whether any cell it touches is set in ``mask`` or lies outside it.

    Parameters
    ----------
    mask : ndarray of bool, shape (H, W)
        Blocked cells, indexed ``mask[iy, ix]``.
    uv0, uv1 : array_like, shape (N, 2)
        Segment end points in grid coordinates.
    eps : float
        Widening, in cells, that makes the test conservative against rounding.

    Examples
    --------
    >>> import numpy as np
    >>> mask = np.zeros((3, 3), bool); mask[1, 1] = True
    >>> segments_touch_mask(mask, [[0.5, 0.5], [0.5, 0.5]], [[2.5, 0.5], [0.5, 2.5]])
    array([False, False])
    >>> segments_touch_mask(mask, [[0.5, 0.5]], [[2.5, 2.5]])  # through the centre cell
    array([ True])
    """
    a, b = _segments(uv0, uv1)
    out = np.zeros(len(a), dtype=np.bool_)
    _touch_mask_kernel(np.ascontiguousarray(mask, dtype=np.bool_), a, b, float(eps), out)
    return out


def touched_cells(uv0: ArrayLike, uv1: ArrayLike, eps: float = TOUCH_EPS) -> NDArray[np.int64]:
    """Cells ``(ix, iy)`` whose closed squares touch one segment (supercover), column by column.

    Examples
    --------
    >>> touched_cells([0.5, 0.5], [1.5, 0.5]).tolist()
    [[0, 0], [1, 0]]
    >>> len(touched_cells([0.5, 0.5], [1.5, 1.5]))  # the corner touches all four
    4
    """
    a, b = _segments(uv0, uv1)
    if len(a) != 1:
        raise InvalidArgument("touched_cells takes one segment")
    cols = _touch_columns(a[0, 0], a[0, 1], b[0, 0], b[0, 1], float(eps))
    cells = [(c, r) for c, lo, hi in cols.tolist() for r in range(lo, hi + 1)]
    return np.array(cells, dtype=np.int64).reshape(-1, 2)


@nb.njit(cache=True, nogil=True)
def _crossings(p0, p1):  # pragma: no cover - compiled
    """Sorted parameters in (0, 1) at which p0 + t (p1 - p0) crosses integer lines."""
    d = p1 - p0
    if d == 0.0:
        return np.empty(0, np.float64)
    lo, hi = min(p0, p1), max(p0, p1)
    first = math.floor(lo) + 1
    last = math.ceil(hi) - 1
    n = max(0, last - first + 1)
    t = np.empty(n, np.float64)
    for k in range(n):
        t[k] = ((first + k) - p0) / d
    if d < 0:
        t = t[::-1].copy()
    return t


@nb.njit(cache=True, nogil=True)
def _traverse(u0, v0, u1, v1):  # pragma: no cover - compiled
    tu = _crossings(u0, u1)
    tv = _crossings(v0, v1)
    ts = np.empty(tu.size + tv.size + 2, np.float64)
    ts[0] = 0.0
    i = j = 0
    k = 1
    while i < tu.size or j < tv.size:
        if j >= tv.size or (i < tu.size and tu[i] <= tv[j]):
            ts[k] = tu[i]
            i += 1
        else:
            ts[k] = tv[j]
            j += 1
        k += 1
    ts[k] = 1.0
    length = math.hypot(u1 - u0, v1 - v0)
    cells = np.empty((k, 2), np.int64)
    lens = np.empty(k, np.float64)
    m = 0
    for q in range(k):
        dt = ts[q + 1] - ts[q]
        if dt <= 0.0:
            continue  # a corner crossing: both lines crossed at the same point
        tm = 0.5 * (ts[q] + ts[q + 1])
        cells[m, 0] = math.floor(u0 + tm * (u1 - u0))
        cells[m, 1] = math.floor(v0 + tm * (v1 - v0))
        lens[m] = dt * length
        m += 1
    if m == 0:  # a zero-length segment lies in the cell of its point
        cells[0, 0] = math.floor(u0)
        cells[0, 1] = math.floor(v0)
        lens[0] = 0.0
        m = 1
    return cells[:m], lens[:m]


def traversed_cells(
    uv0: ArrayLike, uv1: ArrayLike
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Cells ``(ix, iy)`` one segment passes through, in order, and the length in each.

    Examples
    --------
    >>> cells, lengths = traversed_cells([0.5, 0.5], [2.5, 0.5])
    >>> cells.tolist(), lengths.tolist()
    ([[0, 0], [1, 0], [2, 0]], [0.5, 1.0, 0.5])
    """
    a, b = _segments(uv0, uv1)
    if len(a) != 1:
        raise InvalidArgument("traversed_cells takes one segment")
    return _traverse(a[0, 0], a[0, 1], b[0, 0], b[0, 1])


@nb.njit(cache=True, nogil=True, inline="always")
def _line_params(p0, p1):  # pragma: no cover - compiled
    """First crossing parameter, its increment and the count of grid lines crossed in (0, 1)."""
    d = p1 - p0
    if d > 0:
        first = math.floor(p0) + 1
        n = max(0, math.ceil(p1) - 1 - first + 1)
        return (first - p0) / d, 1.0 / d, n
    if d < 0:
        first = math.ceil(p0) - 1
        n = max(0, first - (math.floor(p1) + 1) + 1)
        return (first - p0) / d, -1.0 / d, n
    return 2.0, 0.0, 0


#: Pieces of a segment shorter than this (cells) add no cell to the plain sum.
_SUM_MIN_STEP = 1e-9


#: Side of the square tiles, in cells, that the walk can jump over (``tiles``).
TILE = 16


@nb.njit(cache=True, nogil=True)
def _exit_param(p0, p1, tile_index, t0, dt, n):  # pragma: no cover - compiled
    """Parameter of the grid line that ends tile ``tile_index`` along one axis.

    The value is computed as the traversal computes its crossing ``k``
    (``t0 + k * dt``), so it is one of the traversal's own event times; 2.0
    if the segment ends before that line (or does not move on this axis),
    -1.0 if the line lies behind the start (a midpoint rounded into the
    tile: the caller then does not jump).
    """
    d = p1 - p0
    if d > 0:
        k = (tile_index + 1) * TILE - (math.floor(p0) + 1)
    elif d < 0:
        k = (math.ceil(p0) - 1) - tile_index * TILE
    else:
        return 2.0
    if k < 0:
        return -1.0
    if k >= n:
        return 2.0
    return t0 + k * dt


@nb.njit(cache=True, nogil=True, inline="always")
def _first_after(t0, dt, n, k, t):  # pragma: no cover - compiled
    """The first crossing index ``>= k`` whose time ``t0 + index * dt`` exceeds ``t`` (or ``n``).

    The times are non-decreasing in the index; start from the estimate
    ``(t - t0) / dt + 1`` and correct it by exact comparisons, so the answer
    is the one a scan from ``k`` would give, in O(1) steps.
    """
    if k >= n or not t0 + k * dt <= t:  # (a NaN time stops the scan too)
        return k
    m = min(n, max(k + 1, int((t - t0) / dt) + 1))
    while m > k + 1 and t0 + (m - 1) * dt > t:
        m -= 1
    while m < n and t0 + m * dt <= t:
        m += 1
    return m


@nb.njit(cache=True, nogil=True)
def segment_integral_scalar(values, u0, v0, u1, v1, weighted, tiles=None):  # pragma: no cover
    """One segment's integral (``weighted``) or cell sum, for other compiled kernels.

    The same walk as ``traversed_cells`` without allocating (the two sequences
    of grid-line crossings are merged on the fly); ``inf`` outside the grid.
    Call it from numba code; from Python use :func:`segment_integrals`.

    ``tiles`` (weighted integrals only): the :func:`uniform_tiles` of ``values``.
    Where a piece's cell lies in a tile whose entry is not NaN (the tile and a
    one-cell ring around it are inside the map and hold that one value) the
    walk jumps to the tile's exit crossing and adds ``value * length inside``.
    The pieces jumped over all lie in the widened tile (rounding moves a
    midpoint by far less than a cell), so each had that value: over a zero
    tile each would have added an exact zero and the sum is the same bit for
    bit; over a non-zero tile one product replaces a sum of products, equal up
    to rounding (a few ulps per tile). Without ``tiles`` the jump is compiled out.
    """
    h, w = values.shape
    tx, dtx, nx = _line_params(u0, u1)
    ty, dty, ny = _line_params(v0, v1)
    length = math.hypot(u1 - u0, v1 - v0)
    i = j = 0
    t_prev = 0.0
    total = 0.0
    while True:
        t = 1.0
        if i < nx:
            t = min(t, tx + i * dtx)
        if j < ny:
            t = min(t, ty + j * dty)
        # Zero-length steps are corner crossings. Through a corner the two crossing
        # times can also differ by a rounding error: a step of ~1e-16 into the diagonal
        # neighbour that weighs nothing in the integral but would count a whole cell in
        # the plain sum, so the sum skips steps under _SUM_MIN_STEP cells.
        if t > t_prev and (weighted or (t - t_prev) * length > _SUM_MIN_STEP):
            tm = 0.5 * (t + t_prev)
            c = math.floor(u0 + tm * (u1 - u0))
            r = math.floor(v0 + tm * (v1 - v0))
            if c < 0 or r < 0 or c >= w or r >= h:
                return np.inf
            if tiles is not None:
                tile_value = tiles[r // TILE, c // TILE]
                if tile_value == tile_value:  # not NaN: a uniform tile, jump over it
                    t_exit = min(
                        _exit_param(u0, u1, c // TILE, tx, dtx, nx),
                        _exit_param(v0, v1, r // TILE, ty, dty, ny),
                    )
                    # t_exit is an event time, so it is <= t_prev (rounding: no jump) or >= t.
                    if t_exit > t_prev:
                        if t_exit >= 1.0:
                            return total + tile_value * ((1.0 - t_prev) * length)
                        total += tile_value * ((t_exit - t_prev) * length)
                        # The state the traversal has once it has passed every event <= t_exit.
                        i = _first_after(tx, dtx, nx, i, t_exit)
                        j = _first_after(ty, dty, ny, j, t_exit)
                        t_prev = t_exit
                        continue
            total += values[r, c] * ((t - t_prev) * length if weighted else 1.0)
        if t >= 1.0:
            return total
        if i < nx and tx + i * dtx == t:
            i += 1
        if j < ny and ty + j * dty == t:
            j += 1
        t_prev = t


@nb.njit(cache=True, nogil=True)
def _integrals_kernel(values, a, b, weighted, out):  # pragma: no cover - compiled
    for i in range(a.shape[0]):
        out[i] = segment_integral_scalar(values, a[i, 0], a[i, 1], b[i, 0], b[i, 1], weighted)


def segment_integrals(values: ArrayLike, uv0: ArrayLike, uv1: ArrayLike) -> NDArray[np.float64]:
    """Integral of a piecewise-constant cell field along each segment (cells x value).

    ``sum(values[cell] * length_in_cell)`` over the traversed cells; ``inf``
    for a segment that leaves the grid. With ``values = 1`` it is the length.

    Examples
    --------
    >>> import numpy as np
    >>> field = np.array([[1.0, 3.0]])
    >>> segment_integrals(field, [[0.5, 0.5]], [[1.5, 0.5]])
    array([2.])
    """
    return _run_integrals(values, uv0, uv1, weighted=True)


def segment_cell_sums(values: ArrayLike, uv0: ArrayLike, uv1: ArrayLike) -> NDArray[np.float64]:
    """Sum of a cell field over the cells each segment traverses (each cell counted once).

    A segment lying in a single cell sums that cell; corner crossings add no
    cell, nor does a piece shorter than 1e-9 cells (a corner crossing blurred by
    rounding); ``inf`` for a segment that leaves the grid.

    Examples
    --------
    >>> import numpy as np
    >>> field = np.array([[1.0, 3.0]])
    >>> segment_cell_sums(field, [[0.5, 0.5]], [[1.5, 0.5]])
    array([4.])
    """
    return _run_integrals(values, uv0, uv1, weighted=False)


def _run_integrals(values: ArrayLike, uv0: ArrayLike, uv1: ArrayLike, weighted: bool):
    vals = np.ascontiguousarray(np.asarray(values, dtype=np.float64))
    if vals.ndim != 2:
        raise InvalidArgument(f"values must be a 2-D cell field, got shape {vals.shape}")
    a, b = _segments(uv0, uv1)
    out = np.empty(len(a), dtype=np.float64)
    _integrals_kernel(vals, a, b, weighted, out)
    return out


@nb.njit(cache=True, nogil=True)
def _uniform_tiles_kernel(values, out):  # pragma: no cover - compiled
    h, w = values.shape
    for tr in range(out.shape[0]):
        for tc in range(out.shape[1]):
            r0, r1 = tr * TILE - 1, (tr + 1) * TILE + 1
            c0, c1 = tc * TILE - 1, (tc + 1) * TILE + 1
            out[tr, tc] = np.nan
            if r0 < 0 or c0 < 0 or r1 > h or c1 > w:
                continue
            first = values[r0, c0]
            if not math.isfinite(first):
                continue
            same = True
            for r in range(r0, r1):
                for c in range(c0, c1):
                    if values[r, c] != first:
                        same = False
                        break
                if not same:
                    break
            if same:
                out[tr, tc] = first


def uniform_tiles(values: NDArray[np.float64]) -> NDArray[np.float64]:
    """The value of each tile (``TILE`` cells square) the fast walk may jump over, else NaN.

    A tile qualifies when it and the ring of cells around it lie inside the
    map and all hold one finite value. Shape ``(ceil(h / TILE), ceil(w / TILE))``.

    Examples
    --------
    >>> field = np.zeros((80, 80)); field[47:65, 47:65] = 2.0
    >>> uniform_tiles(field)[1:4, :4].tolist()  # border tiles' rings leave the map: NaN
    [[nan, 0.0, 0.0, 0.0], [nan, 0.0, nan, nan], [nan, 0.0, nan, 2.0]]
    """
    h, w = values.shape
    out = np.empty((-(-h // TILE), -(-w // TILE)))
    _uniform_tiles_kernel(np.ascontiguousarray(values, dtype=np.float64), out)
    return out
