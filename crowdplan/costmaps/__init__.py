"""Cost layers aligned with a map: crowd density, proxemics, predicted occupancy, edge costs.

Every cost a planner pays lives here: the camera crowd density (``density``),
proxemics (``proxemics``), predicted occupancy in (x, y, t) (``predicted``), the
composition of weighted layers (``compose``), the compiled edge costs planners'
kernels use (``edge_kernels``) and the space-time people cost of RRTX
(``people_cost``, ``people_kernel``). The names below load their module on first
use, so a planner that imports one edge kernel does not load the people models.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

#: Each public name and the module that defines it.
_EXPORTS = {
    "COST_PARTS": "compose",
    "Camera": "density",
    "CameraLayout": "density",
    "CostLayer": "compose",
    "CostPart": "compose",
    "CrowdDensityMap": "density",
    "EdgeCostForm": "edge_cost",
    "HALL_INTIMATE": "proxemics",
    "HALL_PERSONAL": "proxemics",
    "HALL_PUBLIC": "proxemics",
    "HALL_SOCIAL": "proxemics",
    "LayerUnit": "compose",
    "PersonalSpace": "proxemics",
    "PlanningCost": "compose",
    "PredictedOccupancy": "predicted",
    "edge_costs": "edge_cost",
    "occupancy_probability": "density",
    "people_per_metre": "compose",
    "proxemic_cost": "proxemics",
    "proxemic_layer": "proxemics",
}

__all__ = [
    "COST_PARTS",
    "HALL_INTIMATE",
    "HALL_PERSONAL",
    "HALL_PUBLIC",
    "HALL_SOCIAL",
    "Camera",
    "CameraLayout",
    "CostLayer",
    "CostPart",
    "CrowdDensityMap",
    "EdgeCostForm",
    "LayerUnit",
    "PersonalSpace",
    "PlanningCost",
    "PredictedOccupancy",
    "edge_costs",
    "occupancy_probability",
    "people_per_metre",
    "proxemic_cost",
    "proxemic_layer",
]


#: Submodules reachable as attributes of the package (``crowdplan.costmaps.density``).
_MODULES = (
    "compose",
    "crowd_layer",
    "density",
    "edge_cost",
    "edge_kernels",
    "people_cost",
    "people_kernel",
    "predicted",
    "proxemics",
)


def __getattr__(name: str) -> Any:
    if name in _MODULES:
        return importlib.import_module(f"{__name__}.{name}")
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS) | set(_MODULES))


if TYPE_CHECKING:
    from crowdplan.costmaps.compose import (
        COST_PARTS,
        CostLayer,
        CostPart,
        LayerUnit,
        PlanningCost,
        people_per_metre,
    )
    from crowdplan.costmaps.density import (
        Camera,
        CameraLayout,
        CrowdDensityMap,
        occupancy_probability,
    )
    from crowdplan.costmaps.edge_cost import EdgeCostForm, edge_costs
    from crowdplan.costmaps.predicted import PredictedOccupancy
    from crowdplan.costmaps.proxemics import (
        HALL_INTIMATE,
        HALL_PERSONAL,
        HALL_PUBLIC,
        HALL_SOCIAL,
        PersonalSpace,
        proxemic_cost,
        proxemic_layer,
    )
