"""Cost layers aligned with a map: crowd density, proxemics, predicted occupancy."""

from __future__ import annotations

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
