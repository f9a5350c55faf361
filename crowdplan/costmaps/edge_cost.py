"""Crowd cost of straight edges through a cell field, for many edges at once.

Two forms (the source's, and one that does not depend on the resolution or the
edge's direction):

``"sum"``
    The source's form: the sum of the probabilities of the cells the edge
    traverses, each cell once. It grows with the cell count, so a diagonal
    edge pays up to sqrt(2) more than an axis-aligned one of the same length,
    and the value depends on the resolution.
``"length_weighted"``
    ``sum(P_c * l_c) / h``: each cell weighted by the length ``l_c`` of the
    edge inside it, over the cell size ``h``. Direction-independent, and equal
    to the plain sum for an edge that crosses whole cells along an axis. This
    is the form A* uses for its cost layer.

Cells are found by exact traversal (``crowdplan.maps.traversal``); an edge
that leaves the map costs ``inf``.
"""

from __future__ import annotations

from typing import Literal

from numpy.typing import ArrayLike, NDArray

from crowdplan.core import InvalidArgument
from crowdplan.maps.grid import OccupancyGrid
from crowdplan.maps.traversal import segment_cell_sums, segment_integrals

__all__ = ["EdgeCostForm", "edge_costs"]

EdgeCostForm = Literal["sum", "length_weighted"]


def edge_costs(
    values: ArrayLike,
    grid: OccupancyGrid,
    p0: ArrayLike,
    p1: ArrayLike,
    form: EdgeCostForm = "length_weighted",
) -> NDArray:
    """Cost of each edge ``p0[i] -> p1[i]`` (world metres, (N, 2)) through ``values`` (H, W).

    Examples
    --------
    >>> import numpy as np
    >>> from crowdplan.maps.grid import OccupancyGrid
    >>> grid = OccupancyGrid(np.zeros((1, 3), np.int8), resolution=0.5)
    >>> p = np.array([[0.2, 0.3, 0.4]])
    >>> edge_costs(p, grid, [[0.25, 0.25]], [[1.25, 0.25]], form="sum")
    array([0.9])
    >>> edge_costs(p, grid, [[0.25, 0.25]], [[1.25, 0.25]])  # half cells at both ends
    array([0.6])
    """
    if form not in ("sum", "length_weighted"):
        raise InvalidArgument(f"edge cost form must be 'sum' or 'length_weighted', got {form!r}")
    a = grid.world_to_grid(p0)
    b = grid.world_to_grid(p1)
    if form == "sum":
        return segment_cell_sums(values, a, b)
    return segment_integrals(values, a, b)
