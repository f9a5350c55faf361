"""The one registry mechanism: lazy built-ins, entry-point plugins, clear errors."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from crowdplan.core import InvalidArgument, InvalidPlanner
from crowdplan.core.plugins import (
    CROWD_SIMULATORS,
    MAPS,
    PLANNERS,
    REPLANNERS,
    SCENARIOS,
    TRACKERS,
)
from crowdplan.core.registry import Registry

PLUGIN_MODULE = '''
"""A third-party planner: a straight line, registered only through its entry point."""
import numpy as np
from crowdplan.planners import CostBreakdown, PlanResult, PlanStats


class StraightLine:
    """Straight line from start to goal (a test plugin)."""

    name = "straight"

    def plan(self, problem):
        pts = np.array([problem.start[:2], problem.goal[:2]])
        length = float(np.linalg.norm(pts[1] - pts[0]))
        return PlanResult(pts, CostBreakdown(length=length, total=length),
                          PlanStats(planner="straight", time_s=0.0))
'''


def _python(code: str, **env: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=False,
        env={**os.environ, **env},
    )


def test_astar_planner_loads_neither_ompl_nor_rrtx():
    proc = _python(
        "import sys; from crowdplan.planners import make_planner; make_planner('astar'); "
        "print(sorted(m for m in ('ompl', 'crowdplan.planners.rrtx', "
        "'crowdplan.planners.rrtstar') if m in sys.modules))"
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"


def test_listing_names_imports_no_planner():
    proc = _python(
        "import sys; from crowdplan.core.plugins import PLANNERS; n = PLANNERS.names(); "
        "print(len(n), any(m.startswith('crowdplan.planners.') for m in sys.modules))"
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["9", "False"]


def test_every_declared_builtin_registers_itself():
    for registry in (PLANNERS, REPLANNERS, TRACKERS, CROWD_SIMULATORS, SCENARIOS, MAPS):
        entries = registry.entries()
        assert [e.name for e in entries] == registry.names()
        assert all(callable(e.obj) for e in entries if registry is not MAPS)


def test_unknown_names_raise_the_registry_error_listing_the_names():
    with pytest.raises(InvalidPlanner, match="no planner named 'dijkstra'; available: astar,"):
        PLANNERS.get("dijkstra")
    with pytest.raises(InvalidArgument, match="no tracker named 'lqr'; trackers: mpc, pure_pur"):
        TRACKERS.make("lqr")


def test_register_twice_and_bad_options_are_errors():
    shapes: Registry[object] = Registry("shape", group=None)
    shapes.register("dot", dict)
    with pytest.raises(ValueError, match="registered twice"):
        shapes.register("dot", list)
    with pytest.raises(InvalidArgument, match="non-empty string"):
        shapes.register("", list)
    with pytest.raises(InvalidArgument, match="planner 'astar' has no option"):
        PLANNERS.make("astar", radius=3)


def test_choices_answer_membership_without_scanning_plugins():
    registry: Registry[object] = Registry("tracker", group="crowdplan.no-such-group")
    registry.declare("mpc", "crowdplan.tracking.wheelchair")
    choices = registry.choices()
    assert "mpc" in choices
    assert registry._plugins is None  # no entry-point scan for a built-in name
    assert "lqr" not in choices
    assert list(choices) == ["mpc"]


def test_declared_module_must_register_its_name():
    registry: Registry[object] = Registry("thing", group=None)
    registry.declare("ghost", "crowdplan.core.errors")
    with pytest.raises(RuntimeError, match="did not register 'ghost'"):
        registry.get("ghost")


@pytest.fixture()
def plugin_dist(tmp_path: Path) -> Path:
    """A third-party distribution on disk that declares a planner entry point."""
    (tmp_path / "straight_plugin.py").write_text(textwrap.dedent(PLUGIN_MODULE))
    info = tmp_path / "straight_plugin-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: straight-plugin\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(
        "[crowdplan.planners]\nstraight = straight_plugin:StraightLine\n"
    )
    return tmp_path


def test_entry_point_planner_plans_through_the_cli(plugin_dist, tmp_path):
    """A planner installed by another package is found by name, in the library and the CLI."""
    pythonpath = os.pathsep.join([str(plugin_dist), os.environ.get("PYTHONPATH", "")])
    proc = _python(
        "from crowdplan.cli import main; raise SystemExit(main(['plan', '--map', 'station', "
        "'--start', '20', '1.5', '--goal', '20', '4', '--planner', 'straight']))",
        PYTHONPATH=pythonpath,
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert summary["planner"] == "straight"
    assert summary["length"] == pytest.approx(2.5)
    listed = _python(
        "from crowdplan.core.plugins import PLANNERS; print(PLANNERS.names()[-1])",
        PYTHONPATH=pythonpath,
    )
    assert listed.stdout.strip() == "straight"


def test_an_astar_plan_command_loads_only_what_it_uses():
    """Start-up: ``crowdplan plan`` with A* imports no OMPL, RRTX, people models or plotting."""
    proc = _python(
        "import io, contextlib, sys\n"
        "from crowdplan.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    code = main(['plan', '--map', 'station', '--start', '20', '1.5', '--goal', '27.5',"
        " '23.8'])\n"
        "heavy = ('ompl', 'crowdplan.planners.rrtx', 'crowdplan.humans', 'crowdplan.sim',"
        " 'crowdplan.navigation', 'crowdplan.tracking', 'matplotlib', 'shapely', 'fcl', 'osqp',"
        " 'casadi')\n"
        "print(code, sorted(m for m in heavy if m in sys.modules))\n"
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split("\n")[-2] == "0 []"


def test_entry_point_tracker_is_found_by_the_simulator_config(tmp_path):
    """A tracker from another package's entry point is a valid ``SimConfig.tracker`` name."""
    (tmp_path / "stop_tracker.py").write_text(
        textwrap.dedent(
            '''
            from crowdplan.tracking import PurePursuit

            class Stop(PurePursuit):
                """Pure pursuit under another name (a test plugin)."""
            '''
        )
    )
    info = tmp_path / "stop_tracker-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: stop-tracker\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text("[crowdplan.trackers]\nstop = stop_tracker:Stop\n")
    proc = _python(
        "from crowdplan.sim import SimConfig, make_tracker, tracker_names\n"
        "SimConfig(tracker='stop')\n"
        "print(tracker_names()[-1], type(make_tracker('stop')).__name__)\n",
        PYTHONPATH=os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")]),
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["stop", "Stop"]
