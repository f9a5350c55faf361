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
    "segment_cell_sums",
    "segment_integral_scalar",
    "segment_integrals",
    "segments_touch_mask",
    "touched_cells",
    "traversed_cells",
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


@nb.njit(cache=True, nogil=True)
def segment_integral_scalar(values, u0, v0, u1, v1, weighted):  # pragma: no cover - compiled
    """One segment's integral (``weighted``) or cell sum, for other compiled kernels.

    The same walk as ``traversed_cells`` without allocating (the two sequences
    of grid-line crossings are merged on the fly); ``inf`` outside the grid.
    Call it from numba code; from Python use :func:`segment_integrals`.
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
