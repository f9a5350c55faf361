"""Weighted composition of cost layers into one planning cost.

Each :class:`CostLayer` is a non-negative cell field aligned with the map (a
crowd occupancy probability, a proxemic cost, ...) with a weight, the part of
the cost breakdown it belongs to, and its unit:

``"per_cell"``
    the value is the cost of crossing one whole cell (the source's occupancy
    probability ``P``): an edge pays ``sum(P_c * l_c) / h``, the
    length-weighted form of ``costmaps.edge_cost``;
``"per_metre"``
    the value is already a cost per metre travelled (for example the
    expected number of people met per metre, :func:`people_per_metre`), which
    does not change with the resolution.

:class:`PlanningCost` turns them into

* a **per-metre field** for grid search: ``sum_i w_i * values_i / h`` for
  per-cell layers plus ``sum_j w_j * values_j`` for per-metre ones
  (A* integrates this field along its steps);
* **edge costs per part** for sampling planners and for scoring any path,
  in either edge form.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crowdplan.core import InvalidArgument
from crowdplan.costmaps.edge_cost import EdgeCostForm, edge_costs
from crowdplan.maps.grid import OccupancyGrid

__all__ = ["COST_PARTS", "CostLayer", "CostPart", "LayerUnit", "PlanningCost", "people_per_metre"]

CostPart = Literal["crowd", "proxemic", "prediction"]
COST_PARTS: tuple[str, ...] = ("crowd", "proxemic", "prediction")
LayerUnit = Literal["per_cell", "per_metre"]


def people_per_metre(
    probabilities: ArrayLike, cell_area: float, band_width: float
) -> NDArray[np.float64]:
    """Expected people met per metre of travel, from per-cell occupancy probabilities.

    ``P / A_c`` is the density of people (per m^2) under the source's model;
    times the width of the band in which a person's centre means contact
    (robot diameter plus a person's), it is the expected number of people
    whose centre lies in the band swept per metre: resolution-independent
    (the density form: with uniform density ``rho`` a straight edge of length ``L``
    costs ``rho L w``, ``w`` the band's width, whatever the resolution and direction).

    Examples
    --------
    >>> people_per_metre([[0.0025]], cell_area=0.0025, band_width=1.5)  # 1 person/m^2
    array([[1.5]])
    """
    p = np.asarray(probabilities, dtype=np.float64)
    if not (cell_area > 0 and band_width > 0):
        raise InvalidArgument("cell_area and band_width must be > 0")
    return p / cell_area * band_width


@dataclass(frozen=True, eq=False)
class CostLayer:
    """A named, weighted cell field (H, W) of values ``>= 0``."""

    name: str
    values: NDArray[np.float64]
    weight: float = 1.0
    part: CostPart = "crowd"
    unit: LayerUnit = "per_cell"

    def __post_init__(self) -> None:
        values = np.array(self.values, dtype=np.float64)
        if values.ndim != 2:
            raise InvalidArgument(f"layer {self.name!r} must be a 2-D field, got {values.shape}")
        if not np.all(np.isfinite(values)) or np.any(values < 0):
            raise InvalidArgument(f"layer {self.name!r} values must be finite and >= 0")
        if not (np.isfinite(self.weight) and self.weight >= 0):
            raise InvalidArgument(f"layer {self.name!r} weight must be >= 0, got {self.weight!r}")
        if self.part not in COST_PARTS:
            raise InvalidArgument(f"layer {self.name!r} part must be one of {COST_PARTS}")
        if self.unit not in ("per_cell", "per_metre"):
            raise InvalidArgument(f"layer {self.name!r} unit must be 'per_cell' or 'per_metre'")
        values.setflags(write=False)
        object.__setattr__(self, "values", values)


@dataclass(frozen=True, eq=False)
class PlanningCost:
    """Cost layers on one map, combined with their weights.

    Examples
    --------
    >>> import numpy as np
    >>> from crowdplan.maps.grid import OccupancyGrid
    >>> grid = OccupancyGrid(np.zeros((2, 4), np.int8), resolution=0.5)
    >>> crowd = CostLayer("crowd", np.full((2, 4), 0.2), weight=3.0)
    >>> cost = PlanningCost(grid, [crowd])
    >>> round(float(cost.per_metre()[0, 0]), 9)  # 3 * 0.2 per 0.5 m cell
    1.2
    >>> round(cost.path_parts([[0.0, 0.25], [2.0, 0.25]])["crowd"], 9)  # 4 cells crossed
    2.4
    """

    grid: OccupancyGrid
    layers: tuple[CostLayer, ...]
    form: EdgeCostForm = "length_weighted"

    def __init__(
        self,
        grid: OccupancyGrid,
        layers: Sequence[CostLayer],
        form: EdgeCostForm = "length_weighted",
    ) -> None:
        object.__setattr__(self, "grid", grid)
        object.__setattr__(self, "layers", tuple(layers))
        object.__setattr__(self, "form", form)
        for layer in self.layers:
            if layer.values.shape != grid.shape:
                raise InvalidArgument(
                    f"layer {layer.name!r} has shape {layer.values.shape}, the map {grid.shape}"
                )

    def per_metre(self) -> NDArray[np.float64]:
        """Extra cost per metre travelled through each cell (H, W), for grid planners."""
        total = np.zeros(self.grid.shape)
        for layer in self.layers:
            scale = 1.0 / self.grid.resolution if layer.unit == "per_cell" else 1.0
            total += layer.weight * scale * layer.values
        return total

    def edge_costs(self, p0: ArrayLike, p1: ArrayLike) -> dict[str, NDArray[np.float64]]:
        """Weighted cost of each edge ``p0[i] -> p1[i]`` (N, 2), per part."""
        n = len(np.asarray(p0, dtype=float).reshape(-1, 2))
        parts = {part: np.zeros(n) for part in COST_PARTS}
        for layer in self.layers:
            if layer.unit == "per_metre":  # always a line integral, in metres
                cost = edge_costs(layer.values, self.grid, p0, p1) * self.grid.resolution
            else:
                cost = edge_costs(layer.values, self.grid, p0, p1, self.form)
            parts[layer.part] = parts[layer.part] + layer.weight * cost
        return parts

    def path_parts(self, positions: ArrayLike) -> dict[str, float]:
        """Cost parts of a polyline (N, 2), summed over its segments."""
        pts = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
        if len(pts) < 2:
            return dict.fromkeys(COST_PARTS, 0.0)
        return {k: float(v.sum()) for k, v in self.edge_costs(pts[:-1], pts[1:]).items()}
