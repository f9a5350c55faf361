"""OMPL's views over a database mixing OMPL's simplified runs and crowdplan's."""

from __future__ import annotations

import sqlite3

from crowdplan.bench import run_campaign
from crowdplan.bench.experiment import load_experiment
from tests.conftest import octile_room

ROOM = octile_room(24, 16, 10)

CAMPAIGN = """
name = "simplified"
seed = 1
repetitions = 2
robot_radius = 0.3

[[maps]]
map = "room.map"
queries = [{start = [3.5, 3.5], goal = [20.5, 3.5]}]

[[planners]]
planner = "astar"

[[planners]]
planner = "ompl:RRTConnect"
options = {simplify = true}

[[budgets]]
time_limit = 1.0
"""


def test_views_rank_crowdplan_runs_beside_ompls_simplified_ones(experiment_file, tmp_path):
    path = experiment_file(CAMPAIGN, files={"room.map": ROOM})
    report = run_campaign(
        load_experiment(path), tmp_path / "out", executor="serial", progress=False, plots=False
    )
    con = sqlite3.connect(report.database)
    try:
        simplification = dict(
            con.execute(
                "SELECT p.name, MAX(r.simplification_time) FROM runs r "
                "JOIN plannerConfigs p ON p.id = r.plannerid GROUP BY p.name"
            ).fetchall()
        )
        ranked = dict(
            con.execute(
                "SELECT p.name, b.avg_total_time FROM bestPlannerConfigs b "
                "JOIN plannerConfigs p ON p.id = b.plannerid"
            ).fetchall()
        )
    finally:
        con.close()
    # OMPL measured its simplification; crowdplan's runs carry 0, not NULL
    assert simplification["geometric_RRTConnect"] > 0
    assert simplification["crowdplan_astar"] == 0.0
    assert set(ranked) == {"crowdplan_astar", "geometric_RRTConnect"}
    assert all(t is not None and t > 0 for t in ranked.values())
