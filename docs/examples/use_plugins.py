"""Register the plug-ins of ``my_plugins.py`` in this process and use them by name.

Run from the repository root: ``python docs/examples/use_plugins.py``. An installed
package would declare the same names as entry points instead (``docs/guide/extending.md``).
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # my_plugins.py lives beside us

import my_plugins

from crowdplan.core import NoValidPathFound
from crowdplan.core.plugins import CROWD_SIMULATORS, MAPS, PLANNERS, SCENARIOS, TRACKERS
from crowdplan.maps.bundled import load_map
from crowdplan.planners import Problem, make_planner
from crowdplan.sim import SimConfig, simulate

PLANNERS.register(
    "straight-line", my_plugins.StraightLine, config_type=my_plugins.StraightLineConfig
)
TRACKERS.register("heading", my_plugins.HeadingTracker)
CROWD_SIMULATORS.register("calm_social_force", my_plugins.calm_social_force)
SCENARIOS.register("standing_group", my_plugins.standing_group)
MAPS.register("hall", my_plugins.HALL)

grid = load_map("hall")
planner = make_planner("straight-line", step=0.02)
result = planner.plan(Problem(grid, start=(2.0, 2.0), goal=(10.0, 2.0), robot_radius=0.6))
print(f"{result.stats.planner}: {result.length:.1f} m")
try:
    planner.plan(Problem(grid, start=(2.0, 4.0), goal=(10.0, 4.0), robot_radius=0.6))
except NoValidPathFound as exc:  # the pillar is in the way; the CLI would exit with 208
    print(f"{type(exc).__name__} (exit code {exc.exit_code}): {exc}")

run = simulate(
    SimConfig(
        map="hall",
        scenario="standing_group",
        n_people=3,
        crowd_simulator="calm_social_force",
        planner="straight-line",
        planner_options={},
        tracker="heading",
        start=(2.0, 2.0, 0.0),
        goal=(10.0, 2.0),
    ),
    progress=False,
)
print(run.outcome, f"{run.metrics['time_to_goal']:.1f} s")
