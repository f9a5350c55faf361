"""Weighted composition of cost layers into one planning cost.

Each :class:`CostLayer` is a non-negative cell field aligned with the map (a
crowd occupancy probability, a proxemic cost, ...) with a weight and the
part of the cost breakdown it belongs to. :class:`PlanningCost` turns them
into

* a **per-metre field** for grid search: ``sum_i w_i * values_i / h`` with
  ``h`` the cell size, so that crossing a whole cell of value ``P`` costs
  ``w * P`` -- the length-weighted edge form of ``costmaps.edge_cost`` --
  whatever the direction (A* integrates this field along its steps);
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

__all__ = ["COST_PARTS", "CostLayer", "CostPart", "PlanningCost"]

CostPart = Literal["crowd", "proxemic", "prediction"]
COST_PARTS: tuple[str, ...] = ("crowd", "proxemic", "prediction")


@dataclass(frozen=True, eq=False)
class CostLayer:
    """A named, weighted cell field (H, W) of values ``>= 0``."""

    name: str
    values: NDArray[np.float64]
    weight: float = 1.0
    part: CostPart = "crowd"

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
            total += layer.weight * layer.values
        return total / self.grid.resolution

    def edge_costs(self, p0: ArrayLike, p1: ArrayLike) -> dict[str, NDArray[np.float64]]:
        """Weighted cost of each edge ``p0[i] -> p1[i]`` (N, 2), per part."""
        n = len(np.asarray(p0, dtype=float).reshape(-1, 2))
        parts = {part: np.zeros(n) for part in COST_PARTS}
        for layer in self.layers:
            parts[layer.part] = parts[layer.part] + layer.weight * edge_costs(
                layer.values, self.grid, p0, p1, self.form
            )
        return parts

    def path_parts(self, positions: ArrayLike) -> dict[str, float]:
        """Cost parts of a polyline (N, 2), summed over its segments."""
        pts = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
        if len(pts) < 2:
            return dict.fromkeys(COST_PARTS, 0.0)
        return {k: float(v.sum()) for k, v in self.edge_costs(pts[:-1], pts[1:]).items()}
