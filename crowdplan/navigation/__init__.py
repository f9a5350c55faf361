"""The navigator: a planner and a tracker behind one call per control cycle.

Navigation code (and :mod:`crowdplan.sim`, which drives the very same object)
calls :meth:`Navigator.step` once per control period with the robot's pose, the
latest laser scans, the tracked people or ceiling-camera counts, and the time.
The navigator turns the scans into obstacles for the tracker, plans when due,
asks the tracker for the command and returns it with what happened
(:class:`NavigatorOutput`).

``Navigator(grid, tracker, planner, config)`` picks one of two loops:

- a *planner* (``plan(problem)``, e.g. ``"astar"``) is planned with once and
  then again when a trigger fires (a timer, a path blocked by unmapped
  obstacles, the people's cost along the path, a stalled tracker):
  :mod:`~crowdplan.navigation.planner_loop`;
- a *replanner* (``update(robot_state, people, t)``, e.g. ``"rrtx"``) is called
  at a fixed rate and returns a timed path the tracker follows in time:
  :mod:`~crowdplan.navigation.replanner_loop`, :mod:`~crowdplan.navigation.replanners`.

Both share :mod:`~crowdplan.navigation.navigator` (the common loop) and
:mod:`~crowdplan.navigation.perception` (scans to points and obstacles, the
memory of unmapped obstacles); :mod:`~crowdplan.navigation.config` says which
:class:`NavigatorConfig` fields each loop reads, and a field the chosen loop
cannot read must keep its default. The design notes (why the final approach,
people as obstacles, the RRTX plan speed) are in ``docs/design/navigation.md``.

People must be :class:`~crowdplan.humans.state.Pedestrians`, which refuses
NaN or infinite positions and velocities, so a NaN never reaches a planner.

Examples
--------
>>> import numpy as np
>>> from crowdplan.maps.grid import OccupancyGrid
>>> from crowdplan.robots import RobotGeometry
>>> from crowdplan.tracking import PurePursuit
>>> grid = OccupancyGrid(np.zeros((60, 100), np.int8), 0.1)  # an empty 10 m x 6 m room
>>> chair = RobotGeometry(body_radius=0.3, planning_radius=0.4)
>>> nav = Navigator(grid, PurePursuit(), "astar", NavigatorConfig(), geometry=chair)
>>> nav.set_goal((8.0, 3.0))
>>> out = nav.step((1.0, 3.0, 0.0), t=0.0)
>>> out.replanned, out.replan_reason, out.command.status
(True, 'start', 'tracking')
>>> out.waypoints[-1].tolist()
[8.0, 3.0]
"""

from crowdplan.navigation.config import NavigatorConfig
from crowdplan.navigation.navigator import Navigator, NavigatorOutput
from crowdplan.navigation.perception import scan_segments
from crowdplan.navigation.planner_loop import PlannerNavigator
from crowdplan.navigation.replanner_loop import ReplannerNavigator
from crowdplan.navigation.replanners import (
    Replanner,
    ReplannerFactory,
    TimedPathLike,
    register_replanner,
    replanner_names,
)
from crowdplan.planners.base import corner_waypoints  # the one waypoint rule, re-exported
from crowdplan.planners.rrtx.closed_loop import RRTX_CLOSED_LOOP, RRTX_PLAN_SPEED  # "rrtx"

__all__ = [
    "RRTX_CLOSED_LOOP",
    "RRTX_PLAN_SPEED",
    "Navigator",
    "NavigatorConfig",
    "NavigatorOutput",
    "PlannerNavigator",
    "Replanner",
    "ReplannerFactory",
    "ReplannerNavigator",
    "TimedPathLike",
    "corner_waypoints",
    "register_replanner",
    "replanner_names",
    "scan_segments",
]
