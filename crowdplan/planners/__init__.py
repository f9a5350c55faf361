"""Planners: a :class:`Problem` in, a :class:`PlanResult` out, chosen by name."""

from __future__ import annotations

from crowdplan.planners.base import (
    CostBreakdown,
    Planner,
    PlanResult,
    PlanStats,
    Problem,
    available_planners,
    corner_waypoints,
    make_planner,
    planner_config_type,
    register_planner,
    resample_path,
)

__all__ = [
    "CostBreakdown",
    "PlanResult",
    "PlanStats",
    "Planner",
    "Problem",
    "available_planners",
    "corner_waypoints",
    "make_planner",
    "planner_config_type",
    "register_planner",
    "resample_path",
]
