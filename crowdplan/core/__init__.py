"""What every crowdplan module may import: the errors, field rules and the one registry.

:mod:`crowdplan.core.errors` holds the error hierarchy (each error with the CLI
exit code it maps to), :mod:`crowdplan.core.fields` the rules a config
dataclass declares with its fields (``v_max: float = positive(0.55)``) and the
``validate`` its ``__post_init__`` calls, :mod:`crowdplan.core.registry` the
:class:`Registry` class, and :mod:`crowdplan.core.plugins` the registries
themselves: planners, replanners, trackers, crowd simulators, scenarios and
bundled maps, with the modules that provide the built-in ones.
"""

from __future__ import annotations

from crowdplan.core.errors import (
    CrowdplanError,
    GoalOccupied,
    GoalOutsideMapBounds,
    InvalidArgument,
    InvalidMapField,
    InvalidMapImage,
    InvalidPlanner,
    MalformedMap,
    MapError,
    MapNotFound,
    NoValidPathFound,
    OutputError,
    PlannerTimedOut,
    PlanningError,
    StartOccupied,
    StartOutsideMapBounds,
    shown,
)
from crowdplan.core.registry import Entry, Registry

__all__ = [
    "CrowdplanError",
    "Entry",
    "GoalOccupied",
    "GoalOutsideMapBounds",
    "InvalidArgument",
    "InvalidMapField",
    "InvalidMapImage",
    "InvalidPlanner",
    "MalformedMap",
    "MapError",
    "MapNotFound",
    "NoValidPathFound",
    "OutputError",
    "PlannerTimedOut",
    "PlanningError",
    "Registry",
    "StartOccupied",
    "StartOutsideMapBounds",
    "shown",
]
