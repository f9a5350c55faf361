"""Cost layers aligned with a map: crowd density, proxemics, predicted occupancy."""

from __future__ import annotations

from crowdplan.costmaps.compose import COST_PARTS, CostLayer, CostPart, PlanningCost
from crowdplan.costmaps.density import (
    Camera,
    CameraLayout,
    CrowdDensityMap,
    occupancy_probability,
)
from crowdplan.costmaps.edge_cost import EdgeCostForm, edge_costs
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
    "PersonalSpace",
    "PlanningCost",
    "edge_costs",
    "occupancy_probability",
    "proxemic_cost",
    "proxemic_layer",
]
