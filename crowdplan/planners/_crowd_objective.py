"""The crowd objective's edge cost for OMPL, with as little work per call as possible.

OMPL calls ``motionCost`` through the Python bindings tens of times per tree
vertex (every near neighbour of every new state), so the edge cost is the
hot path of RRT* with a cost layer. :func:`edge_cost` is the definition,
length plus the exact traversal integral of the per-metre field::

    cost(a -> b) = |b - a| + res * sum(values[cell] * cells traversed in cell)

:func:`edge_cost_fast` returns the same value with less work where the field
is uniform: the map is cut into ``TILE`` x ``TILE`` tiles, and a tile whose
cells and one-cell ring all hold one finite value (and lie inside the map)
is marked with that value (:func:`uniform_tiles`). The walk
(:func:`skipping_integral`) is the traversal's own walk over the same
grid-line crossings; on reaching a piece inside a marked tile it jumps to
the crossing where the segment leaves the tile and adds value x length
inside. Every piece jumped over lies in the widened tile (midpoints move by
rounding only, far below a cell), so it had that value. Over zero tiles the
result is the traversal's bit for bit (each skipped term was an exact
zero); over uniform non-zero tiles (a camera's square of the crowd layer)
one product replaces the sum of the pieces' products, equal up to rounding
(relative 1e-14 or so; tested within 1e-12). A short edge in a uniform
region costs a few operations; a long edge pays per cell only near changes
of the field.

:class:`CrowdEdgeCost` packs the values and the tile values into one array
and calls the compiled kernel through its compiled entry point, skipping
numba's argument type dispatch; each array argument unboxed costs about a
tenth of a microsecond, as much as the walk of a short edge (measured with
``benchmarks/crowd_objective.py``).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numba as nb
import numpy as np
from numpy.typing import NDArray

from crowdplan.core import InvalidArgument
from crowdplan.maps.traversal import _line_params, segment_integral_scalar

__all__ = [
    "TILE",
    "CrowdEdgeCost",
    "edge_cost",
    "edge_cost_fast",
    "edge_cost_packed",
    "skipping_integral",
    "uniform_tiles",
]


@nb.njit(cache=True, nogil=True)
def edge_cost(values, x0, y0, x1, y1, inv_res, res):  # pragma: no cover - compiled
    """Length plus the integral of the per-metre field along a segment (local metres)."""
    integral = segment_integral_scalar(
        values, x0 * inv_res, y0 * inv_res, x1 * inv_res, y1 * inv_res, True
    )
    return math.hypot(x1 - x0, y1 - y0) + res * integral


#: Side of the square tiles, in cells, that the fast walk can jump over.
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
def skipping_integral(values, tiles, u0, v0, u1, v1):  # pragma: no cover - compiled
    """``segment_integral_scalar(values, u0, v0, u1, v1, True)``, jumping over uniform tiles.

    The same walk over the same crossing parameters; where a piece's cell
    lies in a tile whose entry in ``tiles`` is not NaN (the tile and a
    one-cell ring around it are inside the map and hold that one value, see
    :func:`uniform_tiles`), the walk jumps to the tile's exit crossing and
    adds ``value * length inside``. The pieces jumped over all lie in the
    widened tile (rounding moves a midpoint by far less than a cell), so each
    had that value: for a zero tile each would have added an exact zero and
    the sum is unchanged bit for bit; for a non-zero tile the one product
    replaces a sum of products, equal up to rounding (a few ulps per tile).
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
        if t > t_prev:
            tm = 0.5 * (t + t_prev)
            c = math.floor(u0 + tm * (u1 - u0))
            r = math.floor(v0 + tm * (v1 - v0))
            if c < 0 or r < 0 or c >= w or r >= h:
                return np.inf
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
            total += values[r, c] * ((t - t_prev) * length)
        if t >= 1.0:
            return total
        if i < nx and tx + i * dtx == t:
            i += 1
        if j < ny and ty + j * dty == t:
            j += 1
        t_prev = t


@nb.njit(cache=True, nogil=True)
def edge_cost_fast(values, tiles, x0, y0, x1, y1, inv_res, res):  # pragma: no cover - compiled
    """:func:`edge_cost` through :func:`skipping_integral` (``tiles``: :func:`uniform_tiles`)."""
    integral = skipping_integral(
        values, tiles, x0 * inv_res, y0 * inv_res, x1 * inv_res, y1 * inv_res
    )
    return math.hypot(x1 - x0, y1 - y0) + res * integral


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


_PACKED_SIGNATURE = (nb.types.Array(nb.float64, 3, "C"), *([nb.float64] * 6))


@nb.njit(cache=True, nogil=True)
def edge_cost_packed(data, x0, y0, x1, y1, inv_res, res):  # pragma: no cover - compiled
    """:func:`edge_cost_fast` with ``values = data[0]`` and ``tiles = data[1]`` (one array).

    One array argument instead of two: unboxing an array is most of the
    cost of calling a compiled function from Python.
    """
    return edge_cost_fast(data[0], data[1], x0, y0, x1, y1, inv_res, res)


def _compiled_entry(dispatcher: nb.core.registry.CPUDispatcher, signature: tuple) -> Callable:
    """The compiled function for ``signature``, called without numba's type dispatch.

    Falls back to the dispatcher itself if this numba version keeps the entry
    point elsewhere (same results, slower calls).
    """
    dispatcher.compile(signature)
    overload = dispatcher.overloads.get(tuple(signature))
    return getattr(overload, "entry_point", None) or dispatcher


class CrowdEdgeCost:
    """The edge cost over one per-metre field, callable with four floats.

    Parameters
    ----------
    per_metre : array (h, w)
        Non-negative cost per metre of each cell, rows = grid v.
    resolution : float
        Cell size, metres; coordinates are local metres ``(u, v) * resolution``.

    Examples
    --------
    >>> cost = CrowdEdgeCost(np.array([[0.0, 0.0, 0.0, 2.0]] * 3), resolution=0.5)
    >>> cost(0.25, 0.75, 1.25, 0.75)  # zero field: the length
    1.0
    >>> cost(1.5, 0.75, 2.0, 0.75)  # half a metre at 2 per metre, plus the length
    1.5
    """

    def __init__(self, per_metre: NDArray[np.float64], resolution: float) -> None:
        values = np.ascontiguousarray(per_metre, dtype=np.float64)
        if values.ndim != 2:
            raise InvalidArgument(f"per_metre must be a 2-D array, got shape {values.shape}")
        if not (math.isfinite(resolution) and resolution > 0):
            raise InvalidArgument(f"resolution must be > 0 metres, got {resolution!r}")
        h, w = values.shape
        tiles = uniform_tiles(values)
        #: ``data[0]`` the per-metre values, ``data[1, :th, :tw]`` the tile values of
        #: :func:`uniform_tiles` (the rest NaN, never read), for :func:`edge_cost_packed`.
        self.data = np.full((2, h, w), np.nan)
        self.data[0] = values
        self.data[1, : tiles.shape[0], : tiles.shape[1]] = tiles
        self.values, self.tiles = self.data[0], self.data[1, : tiles.shape[0], : tiles.shape[1]]
        self.resolution = float(resolution)
        self.inv_resolution = 1.0 / self.resolution
        #: The compiled kernel, ``kernel(data, x0, y0, x1, y1, inv_resolution, resolution)``,
        #: for callers that avoid the extra Python frame of ``__call__``.
        self.kernel = _compiled_entry(edge_cost_packed, _PACKED_SIGNATURE)

    def __call__(self, x0: float, y0: float, x1: float, y1: float) -> float:
        """Cost of the segment ``(x0, y0) -> (x1, y1)`` in local metres."""
        return self.kernel(self.data, x0, y0, x1, y1, self.inv_resolution, self.resolution)
