"""The registries, and the modules that provide each built-in entry.

One :class:`~crowdplan.core.registry.Registry` per kind of plug-in. A built-in
entry is declared here by the module whose import registers it, so nothing is
imported before it is asked for (``"astar"`` does not load OMPL). A new
built-in planner, tracker or crowd model registers itself in its own module
(``@PLANNERS.register(...)``, ``TRACKERS.register(...)``) and gets one line
here; a third-party package uses the entry-point group instead.

=================  ================================  ===========================
registry           entry-point group                 entry
=================  ================================  ===========================
PLANNERS           ``crowdplan.planners``            factory taking a config
REPLANNERS         ``crowdplan.replanners``          ``factory(grid, goal, radius,
                                                     seed=..., **options)``
TRACKERS           ``crowdplan.trackers``            tracker class (no argument)
CROWD_SIMULATORS   ``crowdplan.crowd_simulators``    ``simulator(config, **kwargs)``
SCENARIOS          ``crowdplan.scenarios``           ``generator(n=, seed=, ...)``
MAPS               ``crowdplan.maps``                a ``BundledMap`` record
=================  ================================  ===========================

Examples
--------
>>> from crowdplan.core.plugins import PLANNERS
>>> "astar" in PLANNERS, "dijkstra" in PLANNERS
(True, False)
"""

from __future__ import annotations

from typing import Any

from crowdplan.core.errors import InvalidArgument, InvalidPlanner, MapNotFound
from crowdplan.core.registry import Registry

__all__ = ["CROWD_SIMULATORS", "MAPS", "PLANNERS", "REPLANNERS", "SCENARIOS", "TRACKERS"]

PLANNERS: Registry[Any] = Registry(
    "planner", "crowdplan.planners", error=InvalidPlanner, plural="available"
)
for _name, _module in (
    ("astar", "crowdplan.planners.astar"),
    ("lattice-astar", "crowdplan.planners.lattice_astar"),
    ("rrtstar", "crowdplan.planners.rrtstar"),
    ("informed-rrtstar", "crowdplan.planners.rrtstar"),
    ("bitstar", "crowdplan.planners.rrtstar"),
    ("prmstar", "crowdplan.planners.rrtstar"),
    ("fmt", "crowdplan.planners.rrtstar"),
    ("rrtstar-mp", "crowdplan.planners.rrtstar_mp"),
    ("rrtx", "crowdplan.planners.rrtx"),
):
    PLANNERS.declare(_name, _module)

REPLANNERS: Registry[Any] = Registry("replanner", "crowdplan.replanners")
REPLANNERS.declare("rrtx", "crowdplan.planners.rrtx.closed_loop")

TRACKERS: Registry[Any] = Registry("tracker", "crowdplan.trackers")
TRACKERS.declare("mpc", "crowdplan.tracking.wheelchair")
TRACKERS.declare("pure_pursuit", "crowdplan.tracking.pure_pursuit")

CROWD_SIMULATORS: Registry[Any] = Registry(
    "crowd simulator", "crowdplan.crowd_simulators", error=InvalidArgument, plural="simulators"
)
CROWD_SIMULATORS.declare("orca", "crowdplan.humans.orca")
CROWD_SIMULATORS.declare("social_force", "crowdplan.humans.social_force")

SCENARIOS: Registry[Any] = Registry("scenario", "crowdplan.scenarios")
SCENARIOS.declare_module("crowdplan.humans.scenarios")

MAPS: Registry[Any] = Registry(
    "bundled map", "crowdplan.maps", error=MapNotFound, plural="bundled maps"
)
MAPS.declare_module("crowdplan.maps.bundled")

del _name, _module
