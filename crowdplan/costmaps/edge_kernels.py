"""Compiled edge costs of the cost layers: the one place planners' kernels take them from.

Each planner searches its own graph, but the price of an edge over a cost
field is defined here once:

* :func:`grid_step` -- grid A*'s step between neighbouring cells: the step's
  length times ``1 + (c_u + c_v) / 2`` (the trapezoid of the per-metre field
  at the two cell centres);
* :func:`cells_integral` -- a motion primitive's crowd cost: the sum of the
  field over the cells its centreline traverses, each times the length
  inside (the cells and lengths are precomputed with the primitive);
* :func:`edge_cost` -- a straight segment's length plus the exact traversal
  integral of a per-metre field (sampling planners, through OMPL)::

      cost(a -> b) = |b - a| + res * sum(values[cell] * cells traversed in cell)

  and :func:`edge_cost_fast`, the same walk jumping over uniform tiles of the
  field (:func:`crowdplan.maps.traversal.uniform_tiles`), bit for bit over
  zero tiles and within rounding over uniform non-zero ones.

:class:`CrowdEdgeCost` packs a field and its tile values into one array and
calls the compiled kernel through its entry point, skipping numba's
argument dispatch: OMPL calls ``motionCost`` through the Python bindings tens
of times per tree vertex, and each array argument unboxed costs about a
tenth of a microsecond, as much as the walk of a short edge
(``benchmarks/crowd_objective.py``; ``docs/design/sampling-planners.md``).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numba as nb
import numpy as np
from numpy.typing import NDArray

from crowdplan.core import InvalidArgument
from crowdplan.maps.traversal import segment_integral_scalar, uniform_tiles

__all__ = [
    "SQRT2",
    "CrowdEdgeCost",
    "cells_integral",
    "diagonal_step",
    "edge_cost",
    "edge_cost_fast",
    "edge_cost_packed",
    "straight_step",
]

#: Length of a diagonal grid step, in cells.
SQRT2 = math.sqrt(2.0)


@nb.njit(cache=True, nogil=True, inline="always")
def straight_step(g, cu, cv):  # pragma: no cover - compiled
    """``g`` plus a one-cell step from a cell of per-metre cost ``cu`` to one of ``cv``.

    The step's length (1 cell) times ``1 + (cu + cv) / 2``, added as
    ``g + 1 + (cu + cv) / 2`` (cells; times the resolution for metres).
    """
    return g + 1.0 + 0.5 * (cu + cv)


@nb.njit(cache=True, nogil=True, inline="always")
def diagonal_step(g, cu, cv):  # pragma: no cover - compiled
    """``g`` plus a diagonal step: ``sqrt(2) * (1 + (cu + cv) / 2)`` cells."""
    return g + SQRT2 * (1.0 + 0.5 * (cu + cv))


@nb.njit(cache=True, nogil=True, inline="always")
def cells_integral(field, base, ptr, cells, lengths, e):  # pragma: no cover - compiled
    """Edge ``e``'s integral over precomputed cells: ``sum(field[base + cell] * length)``.

    ``cells[ptr[e]:ptr[e + 1]]`` are the flat cell offsets the edge traverses
    (from the cell ``base`` it starts in) and ``lengths`` the length in each,
    as a motion primitive stores them.
    """
    s = 0.0
    for k in range(ptr[e], ptr[e + 1]):
        s += field[base + cells[k]] * lengths[k]
    return s


@nb.njit(cache=True, nogil=True)
def edge_cost(values, x0, y0, x1, y1, inv_res, res):  # pragma: no cover - compiled
    """Length plus the integral of the per-metre field along a segment (local metres)."""
    integral = segment_integral_scalar(
        values, x0 * inv_res, y0 * inv_res, x1 * inv_res, y1 * inv_res, True
    )
    return math.hypot(x1 - x0, y1 - y0) + res * integral


@nb.njit(cache=True, nogil=True)
def edge_cost_fast(values, tiles, x0, y0, x1, y1, inv_res, res):  # pragma: no cover - compiled
    """:func:`edge_cost`, jumping over the uniform ``tiles`` of ``values``.

    ``tiles`` is :func:`crowdplan.maps.traversal.uniform_tiles` of ``values``.
    """
    integral = segment_integral_scalar(
        values, x0 * inv_res, y0 * inv_res, x1 * inv_res, y1 * inv_res, True, tiles
    )
    return math.hypot(x1 - x0, y1 - y0) + res * integral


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
