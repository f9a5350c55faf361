"""A small campaign end to end: process pool, OMPL's database, resume, and a local Dask cluster."""

from __future__ import annotations

import json
import shutil
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from crowdplan.bench import run_campaign
from crowdplan.bench.experiment import load_experiment
from crowdplan.bench.runner import ResultStore, SerialExecutor, run_pending
from crowdplan.maps.bundled import load_map
from tests.conftest import octile_room, write_experiment
from tests.oracles import path_is_collision_free

ROOM = octile_room(36, 24, 17)

CAMPAIGN = """
name = "room_test"
seed = 5
repetitions = 2
robot_radius = 0.4
crowd_weights = [4.0]

[[maps]]
map = "room.map"
queries = [{start = [4.5, 19.5], goal = [31.5, 19.5]}]

[[planners]]
planner = "astar"
max_iterations = 0

[[planners]]
planner = "rrtstar"
options = {range = 4.0}

[[planners]]
planner = "ompl:RRTConnect"

[[crowds]]
scenario = "none"

[[crowds]]
label = "counted"
scenario = "density"
density = "density.npy"

[[budgets]]
time_limit = 2.0
max_iterations = 400
"""
N_EXPERIMENTS, N_PLANNERS, N_REPS = 2, 3, 2
N_RUNS = N_EXPERIMENTS * N_PLANNERS * N_REPS


@pytest.fixture(scope="module")
def campaign_file(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("campaign")
    density = np.zeros((24, 36))
    density[:, 20:30] = 0.02  # a busy band right of the wall (rows are bottom-up)
    np.save(root / "density.npy", density)
    return write_experiment(root, CAMPAIGN, "campaign.toml", {"room.map": ROOM})


@pytest.fixture(scope="module")
def process_run(campaign_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("out_process")
    report = run_campaign(
        load_experiment(campaign_file), out, executor="process", workers=2, progress=False
    )
    return report


def _rows(db: Path, sql: str) -> list[tuple]:
    con = sqlite3.connect(db)
    try:
        return con.execute(sql).fetchall()
    finally:
        con.close()


def test_database_holds_every_planners_runs(process_run):
    db = process_run.database
    tables = {
        n for (n,) in _rows(db, "SELECT name FROM sqlite_master WHERE type IN ('table', 'view')")
    }
    assert {
        "experiments",
        "plannerConfigs",
        "enums",
        "runs",
        "progress",
        "bestPlannerConfigs",
        "bestPlannerConfigsPerExperiment",
    } <= tables
    assert _rows(db, "SELECT COUNT(*) FROM experiments") == [(N_EXPERIMENTS,)]
    # Each experiment's crowd weight is a column of its own, as the file set it (0 without
    # a crowd): Planner Arena filters on it.
    weights = _rows(db, "SELECT name, crowd_weight FROM experiments ORDER BY name")
    assert sorted(w for _, w in weights) == [0.0, 4.0]
    per_planner = dict(
        _rows(
            db,
            "SELECT p.name, COUNT(*) FROM runs r "
            "JOIN plannerConfigs p ON p.id = r.plannerid GROUP BY p.name",
        )
    )
    assert per_planner == {
        "crowdplan_astar": N_EXPERIMENTS * N_REPS,
        "crowdplan_rrtstar": N_EXPERIMENTS * N_REPS,
        "geometric_RRTConnect": N_EXPERIMENTS * N_REPS,  # OMPL's own Benchmark, same database
    }
    # every run solved this easy room; status 6 is OMPL's "Exact solution"
    assert _rows(db, "SELECT COUNT(*) FROM runs WHERE solved = 1 AND status = 6") == [(N_RUNS,)]
    assert _rows(db, "SELECT description FROM enums WHERE value = 6") == [("Exact solution",)]
    # crowd cost is zero without a crowd and positive with it, for crowdplan's planners
    by_crowd = _rows(
        db,
        "SELECT e.crowd, MIN(r.crowd_cost), MAX(r.crowd_cost) FROM runs r "
        "JOIN experiments e ON e.id = r.experimentid GROUP BY e.crowd ORDER BY e.crowd",
    )
    assert by_crowd[0][0] == "counted" and by_crowd[0][1] > 0
    assert by_crowd[1] == ("nocrowd", 0.0, 0.0)
    # anytime RRT* has its best cost over time; the views rank all three planners
    progress = _rows(
        db,
        "SELECT COUNT(*), MIN(g.time) FROM progress g JOIN runs r ON r.id = g.runid "
        "JOIN plannerConfigs p ON p.id = r.plannerid WHERE p.name = 'crowdplan_rrtstar'",
    )
    assert progress[0][0] >= N_EXPERIMENTS * N_REPS and progress[0][1] >= 0
    assert len(_rows(db, "SELECT * FROM bestPlannerConfigs")) == N_PLANNERS
    assert (
        len(_rows(db, "SELECT * FROM bestPlannerConfigsPerExperiment"))
        == N_PLANNERS * N_EXPERIMENTS
    )
    # a closed-loop metric stays NULL in a plan-only campaign, replans are 0
    assert _rows(db, "SELECT COUNT(min_human_distance), MAX(replans) FROM runs") == [(0, 0)]


def test_planned_paths_pass_the_independent_collision_check(process_run, campaign_file):
    grid = load_map(str(campaign_file.parent / "room.map"))
    for record in process_run.records:
        if record["log_name"].startswith("crowdplan_"):
            assert path_is_collision_free(grid, np.array(record["path"]), 0.4)
            assert record["properties"]["exact collision free BOOLEAN"] is True


def test_ompls_statistics_script_accepts_the_logs(process_run, tmp_path):
    script = Path(sys.executable).parent / "ompl_benchmark_statistics"
    if not script.exists():
        script = shutil.which("ompl_benchmark_statistics")
    if script is None:
        pytest.skip("ompl_benchmark_statistics is not installed")
    db = tmp_path / "by_script.db"
    done = subprocess.run(
        [str(script), "-d", str(db), *map(str, process_run.logs)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    query = "SELECT COUNT(*), SUM(solved), ROUND(SUM(solution_length), 6) FROM runs"
    assert _rows(db, query) == _rows(process_run.database, query)
    assert _rows(db, "SELECT COUNT(*) FROM progress") == _rows(
        process_run.database, "SELECT COUNT(*) FROM progress"
    )


def test_summary_table_and_plots(process_run):
    lines = process_run.table.splitlines()
    assert lines[0].split()[:4] == ["experiment", "planner", "runs", "solved"]
    assert len(lines) == 1 + N_EXPERIMENTS * N_PLANNERS
    assert all(" 100% " in line for line in lines[1:])
    names = sorted(p.name for p in process_run.plots)
    assert names == ["cost_over_time.png", "distributions.png", "success_rate.png"]
    for path in process_run.plots:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


class CountingExecutor(SerialExecutor):
    def __init__(self) -> None:
        self.keys: list[str] = []

    def imap_unordered(self, fn, items):
        for item in items:
            self.keys.append(item.key)
            yield fn(item)


def _deterministic(record: dict) -> dict:
    props = record["properties"]
    return {
        "path": record["path"],
        **{
            k: props.get(k)
            for k in (
                "solution length REAL",
                "crowd cost REAL",
                "solution cost REAL",
                "iterations INTEGER",
                "status ENUM",
            )
        },
    }


def test_interrupted_campaign_resumes_without_redoing_runs(process_run, campaign_file, tmp_path):
    campaign = load_experiment(campaign_file)
    lines = (process_run.out_dir / "runs.jsonl").read_text().splitlines()
    assert len(lines) == N_RUNS
    # as if killed while writing the 6th record: five whole lines and half of one
    (tmp_path / "runs.jsonl").write_text(
        "\n".join(lines[:5]) + "\n" + lines[5][: len(lines[5]) // 2]
    )
    store = ResultStore(tmp_path / "runs.jsonl")
    assert len(store) == 5
    executor = CountingExecutor()
    records = run_pending(campaign, store, executor, progress=False)
    done_before = {json.loads(line)["key"] for line in lines[:5]}
    assert len(executor.keys) == N_RUNS - 5 and not done_before & set(executor.keys)
    assert len(ResultStore(tmp_path / "runs.jsonl")) == N_RUNS  # the store is whole again
    again = CountingExecutor()
    run_pending(campaign, ResultStore(tmp_path / "runs.jsonl"), again, progress=False)
    assert again.keys == []
    # the resumed runs equal the first campaign's where runs are deterministic
    first = {r["key"]: r for r in process_run.records}
    for r in records:
        if r["deterministic"] and first[r["key"]]["deterministic"]:
            assert _deterministic(r) == _deterministic(first[r["key"]])


def test_local_dask_cluster_gives_the_same_results(process_run, campaign_file, tmp_path):
    pytest.importorskip("distributed")
    report = run_campaign(
        load_experiment(campaign_file),
        tmp_path,
        executor="dask",
        workers=2,
        progress=False,
        plots=False,
    )
    dask_runs = {r["key"]: r for r in report.records}
    process_runs = {r["key"]: r for r in process_run.records}
    assert dask_runs.keys() == process_runs.keys()
    compared = 0
    for key, r in dask_runs.items():
        if r["deterministic"] and process_runs[key]["deterministic"]:
            assert _deterministic(r) == _deterministic(process_runs[key]), r["log_name"]
            compared += 1
    # A* and iteration-budgeted RRT* runs are deterministic; OMPL's time-budgeted ones are not
    assert compared == 2 * N_EXPERIMENTS * N_REPS
    assert _rows(report.database, "SELECT COUNT(*) FROM runs") == [(N_RUNS,)]


def test_a_folder_of_one_campaign_refuses_another(process_run, campaign_file, tmp_path):
    """Another experiment file's runs must not be mixed into a campaign folder's records."""
    from crowdplan.core import OutputError

    shutil.copy(process_run.out_dir / "runs.jsonl", tmp_path / "runs.jsonl")
    other_text = CAMPAIGN.replace('name = "room_test"\nseed = 5', 'name = "other"\nseed = 6')
    other = write_experiment(campaign_file.parent, other_text, "other.toml")
    with pytest.raises(OutputError, match=r"not campaign 'other''s .* --restart"):
        run_campaign(load_experiment(other), tmp_path, executor="serial", progress=False)
    lines = (tmp_path / "runs.jsonl").read_text().splitlines()
    assert len(lines) == N_RUNS  # refused before any run: the folder's records untouched
    assert not (tmp_path / "logs").exists()


def test_summary_numbers_on_hand_made_records():
    """The table's numbers against hand computation: a median that is not the mean, the
    success rate, mean +- sd over solved runs only, and the closed-loop columns."""
    from crowdplan.bench.summary import summary_rows, summary_table

    def rec(exp, planner, time, solved, length=None, kind="planning", **props):
        p = {"time REAL": time, "solved BOOLEAN": solved, "solution length REAL": length}
        return {"spec": {"kind": kind, "experiment": {"name": exp}, "planner": {"label": planner}},
                "properties": {**p, **props}}  # fmt: skip

    runs = [rec("e", "a", 1.0, True, 10.0), rec("e", "a", 2.0, True, 14.0),
            rec("e", "a", 9.0, False, None)]  # fmt: skip
    (row,) = summary_rows(runs)
    assert row["time_median_s"] == 2.0  # the mean would be 4.0
    assert row["success_rate"] == pytest.approx(2 / 3)
    assert row["length_m"].tolist() == [10.0, 14.0]  # solved runs only
    line = summary_table(runs).splitlines()[1]
    assert "67%" in line and "2.000" in line and "12.00 +- 2.00" in line
    loop = [
        rec("c", "astar", 30.0, True, kind="closed_loop", **{"collision BOOLEAN": False,
            "mpc solve time median REAL": 0.002, "time to goal REAL": 20.0}),
        rec("c", "astar", 30.0, True, kind="closed_loop", **{"collision BOOLEAN": True,
            "mpc solve time median REAL": 0.004, "time to goal REAL": 30.0}),
        rec("c", "astar", 30.0, True, kind="closed_loop", **{"collision BOOLEAN": False,
            "mpc solve time median REAL": 0.009, "time to goal REAL": 25.0}),
    ]  # fmt: skip
    (row,) = summary_rows(loop)
    assert row["collisions"] == 1 and row["mpc_solve_median_ms"] == pytest.approx(4.0)
