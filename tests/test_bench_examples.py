"""The example campaigns in ``examples/``: valid files; (slow) one command to a database."""

from __future__ import annotations

import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from crowdplan.bench.experiment import load_experiment

EXAMPLES = Path(__file__).parent.parent / "examples"
# (file, experiments, planner names in the database, runs per planner)
CASES = [
    (
        "bench_station.toml",
        4,
        {
            "crowdplan_astar",
            "crowdplan_rrtstar",
            "crowdplan_informed-rrtstar",
            "crowdplan_fmt",
            "geometric_RRTConnect",
            "geometric_RRTstar",
        },
        4 * 4,
    ),
    ("closed_loop_station.toml", 1, {"crowdplan_astar", "crowdplan_rrtstar"}, 2),
]


@pytest.mark.parametrize(("name", "n_exp", "planners", "per_planner"), CASES)
def test_example_files_are_valid(name, n_exp, planners, per_planner):
    campaign = load_experiment(EXAMPLES / name)
    assert len(campaign.experiments()) == n_exp
    assert {p.log_name for p in campaign.planners} == planners
    assert len(campaign.runs()) == len(planners) * per_planner


def _rows(db: Path, sql: str) -> list[tuple]:
    con = sqlite3.connect(db)
    try:
        return con.execute(sql).fetchall()
    finally:
        con.close()


def _ompl_script() -> Path | None:
    script = Path(sys.executable).parent / "ompl_benchmark_statistics"
    return script if script.exists() else None


@pytest.mark.slow
@pytest.mark.parametrize(("name", "n_exp", "planners", "per_planner"), CASES)
def test_example_runs_with_one_command_into_the_database(
    tmp_path, name, n_exp, planners, per_planner
):
    out = tmp_path / "out"
    script = Path(sys.executable).parent / "crowdplan"  # the console script
    command = [str(script if script.exists() else "crowdplan"), "-q", "bench", str(EXAMPLES / name)]
    done = subprocess.run(
        [*command, "--out", str(out), "--workers", "2"],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert done.returncode == 0, done.stderr
    campaign = load_experiment(EXAMPLES / name)
    db = out / f"{campaign.name}.db"
    assert _rows(db, "SELECT COUNT(*) FROM experiments") == [(n_exp,)]
    counts = dict(
        _rows(
            db,
            "SELECT p.name, COUNT(*) FROM runs r "
            "JOIN plannerConfigs p ON p.id = r.plannerid GROUP BY p.name",
        )
    )
    assert counts == dict.fromkeys(planners, per_planner)
    # every run has OMPL's required columns; the views see every configuration
    assert _rows(db, "SELECT COUNT(*) FROM runs WHERE time IS NULL OR solved IS NULL") == [(0,)]
    assert _rows(db, "SELECT COUNT(DISTINCT runid) FROM progress")[0][0] >= per_planner
    # the views rank every planner in every experiment, with a time for each
    ranked = _rows(db, "SELECT avg_total_time FROM bestPlannerConfigsPerExperiment")
    assert len(ranked) == len(planners) * n_exp and None not in {t for (t,) in ranked}
    assert len(_rows(db, "SELECT * FROM bestPlannerConfigs")) == len(planners)
    if campaign.kind == "closed_loop":
        assert _rows(db, "SELECT COUNT(*) FROM runs WHERE time_in_personal_space IS NULL") == [(0,)]
        assert (out / "plots" / "personal_space.png").exists()
    else:
        assert _rows(db, "SELECT COUNT(*) FROM runs WHERE crowd_cost IS NULL AND solved = 1") == [
            (0,)
        ]
    script = _ompl_script()
    if script is not None:  # OMPL's own script reads the same logs into the same rows
        again = tmp_path / "again.db"
        logs = sorted(str(p) for p in (out / "logs").glob("*.log"))
        subprocess.run([str(script), "-d", str(again), *logs], check=True, capture_output=True)
        query = "SELECT COUNT(*), SUM(solved), ROUND(SUM(time), 6) FROM runs"
        assert _rows(again, query) == _rows(db, query)
