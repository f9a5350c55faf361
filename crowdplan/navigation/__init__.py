"""The navigator: a planner and a tracker behind one call per control cycle.

See :mod:`crowdplan.navigation.navigator`.
"""

from crowdplan.navigation.navigator import (
    RRTX_CLOSED_LOOP,
    RRTX_PLAN_SPEED,
    Navigator,
    NavigatorConfig,
    NavigatorOutput,
    Replanner,
    ReplannerFactory,
    TimedPathLike,
    corner_waypoints,
    register_replanner,
    replanner_names,
    scan_segments,
)

__all__ = [
    "RRTX_CLOSED_LOOP",
    "RRTX_PLAN_SPEED",
    "Navigator",
    "NavigatorConfig",
    "NavigatorOutput",
    "Replanner",
    "ReplannerFactory",
    "TimedPathLike",
    "corner_waypoints",
    "register_replanner",
    "replanner_names",
    "scan_segments",
]
