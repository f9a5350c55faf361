"""The crowd objective's edge cost for OMPL, with as little work per call as possible.

OMPL calls ``motionCost`` through the Python bindings tens of times per tree
vertex (every near neighbour of every new state), so the edge cost is the
hot path of RRT* with a cost layer. :func:`edge_cost` is the definition,
length plus the exact traversal integral of the per-metre field::

    cost(a -> b) = |b - a| + res * sum(values[cell] * cells traversed in cell)

:func:`edge_cost_fast` returns the same value, bit for bit, and skips the
traversal when the segment's cell bounding box, widened by one cell on each
side, holds no non-zero value: a summed-area table of the non-zero cells
answers that in O(1). Every cell the traversal can visit lies in the widened
box (its midpoints deviate from the exact segment by rounding only, far below
one cell), so the integral is a sum of exact zeros there and the cost is the
length exactly. A box that reaches the map's outermost cells, or a
non-finite coordinate, goes to the traversal, which also gives its
out-of-map ``inf``.

:class:`CrowdEdgeCost` holds the arrays and calls the compiled kernel
through its compiled entry point, skipping numba's argument type dispatch
(about a third of the call's overhead; measured in
``benchmarks/crowd_objective.py``).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numba as nb
import numpy as np
from numpy.typing import NDArray

from crowdplan.core import InvalidArgument
from crowdplan.maps.traversal import segment_integral_scalar

__all__ = ["CrowdEdgeCost", "edge_cost", "edge_cost_fast", "nonzero_table"]


@nb.njit(cache=True, nogil=True)
def edge_cost(values, x0, y0, x1, y1, inv_res, res):  # pragma: no cover - compiled
    """Length plus the integral of the per-metre field along a segment (local metres)."""
    integral = segment_integral_scalar(
        values, x0 * inv_res, y0 * inv_res, x1 * inv_res, y1 * inv_res, True
    )
    return math.hypot(x1 - x0, y1 - y0) + res * integral


@nb.njit(cache=True, nogil=True)
def edge_cost_fast(values, table, x0, y0, x1, y1, inv_res, res):  # pragma: no cover - compiled
    """:func:`edge_cost`, without the traversal where the widened box is all zero."""
    h, w = values.shape
    u0, v0, u1, v1 = x0 * inv_res, y0 * inv_res, x1 * inv_res, y1 * inv_res
    umin, umax = min(u0, u1), max(u0, u1)
    vmin, vmax = min(v0, v1), max(v0, v1)
    # Float tests first (False for NaN), so the integer indices below are in range:
    # columns floor(umin) - 1 .. floor(umax) + 1 must lie in 0 .. w - 1.
    if umin >= 1.0 and vmin >= 1.0 and umax < w - 1.0 and vmax < h - 1.0:
        c0 = math.floor(umin) - 1
        c1 = math.floor(umax) + 2  # exclusive
        r0 = math.floor(vmin) - 1
        r1 = math.floor(vmax) + 2
        if table[r1, c1] - table[r0, c1] - table[r1, c0] + table[r0, c0] == 0:
            return math.hypot(x1 - x0, y1 - y0)
    return edge_cost(values, x0, y0, x1, y1, inv_res, res)


def nonzero_table(values: NDArray[np.float64]) -> NDArray[np.int64]:
    """Summed-area table of ``values != 0``: shape ``(h + 1, w + 1)``, first row and column 0.

    ``t[r1, c1] - t[r0, c1] - t[r1, c0] + t[r0, c0]`` counts the non-zero cells
    of rows ``r0:r1`` and columns ``c0:c1`` (NaN counts as non-zero).

    Examples
    --------
    >>> nonzero_table(np.array([[0.0, 2.0], [0.0, 0.0]])).tolist()
    [[0, 0, 0], [0, 0, 1], [0, 0, 1]]
    """
    h, w = values.shape
    table = np.zeros((h + 1, w + 1), np.int64)
    table[1:, 1:] = np.cumsum(np.cumsum(values != 0, axis=0), axis=1)
    return table


_FAST_SIGNATURE = (
    nb.types.Array(nb.float64, 2, "C"),
    nb.types.Array(nb.int64, 2, "C"),
    *([nb.float64] * 6),
)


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
        self.values = values
        self.table = nonzero_table(values)
        self.resolution = float(resolution)
        self.inv_resolution = 1.0 / self.resolution
        #: The compiled kernel, ``kernel(values, table, x0, y0, x1, y1, inv_resolution,
        #: resolution)``, for callers that avoid the extra Python frame of ``__call__``.
        self.kernel = _compiled_entry(edge_cost_fast, _FAST_SIGNATURE)

    def __call__(self, x0: float, y0: float, x1: float, y1: float) -> float:
        """Cost of the segment ``(x0, y0) -> (x1, y1)`` in local metres."""
        return self.kernel(
            self.values, self.table, x0, y0, x1, y1, self.inv_resolution, self.resolution
        )
