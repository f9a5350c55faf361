"""Closed-loop campaigns: validation, one tiny campaign end to end into OMPL's database."""

from __future__ import annotations

import json
import math
import shutil
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from crowdplan.bench import run_campaign
from crowdplan.bench.experiment import ExperimentError, load_experiment
from crowdplan.bench.ompl_log import OUTCOME_ENUM
from crowdplan.bench.worker import closed_loop_reproducible, sim_config
from tests.conftest import write_experiment

# A 3.5 m drive on the station concourse with three people crossing it: A* + MPC
# and RRT* + pure pursuit, two seeds each (a few seconds per run). RRT* plans with an
# iteration cap and no wall-clock budget, so every run is reproducible.
# The station drive both campaigns of this file share (a name goes first).
_DRIVE = """
kind = "closed_loop"
seed = 3
repetitions = 2
robot_radius = 0.6

[[maps]]
map = "station"
queries = [{start = [20.0, 1.5], goal = [20.0, 5.0]}]
"""
CAMPAIGN = (
    'name = "tiny_loop"'
    + _DRIVE
    + """
[[planners]]
planner = "astar"
options = {shortcut = true}
tracker = "mpc"

[[planners]]
planner = "rrtstar"
label = "rrt_pp"
tracker = "pure_pursuit"
max_iterations = 400

[[crowds]]
label = "crossing"
scenario = "circle_crossing"
people = 3
simulator = "orca"

[navigator]
replan_period = 2.0

[[budgets]]
time_limit = 20.0
"""
)
N_PLANNERS, N_REPS = 2, 2


@pytest.fixture(scope="module")
def campaign_file(tmp_path_factory) -> Path:
    return write_experiment(tmp_path_factory.mktemp("loop"), CAMPAIGN, "loop.toml")


@pytest.fixture(scope="module")
def serial_run(campaign_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("loop_out")
    return run_campaign(load_experiment(campaign_file), out, executor="serial", progress=False)


def _rows(db: Path, sql: str) -> list[tuple]:
    con = sqlite3.connect(db)
    try:
        return con.execute(sql).fetchall()
    finally:
        con.close()


def test_spec_passes_the_planner_through_to_the_simulator(campaign_file):
    campaign = load_experiment(campaign_file)
    assert campaign.kind == "closed_loop"
    assert [e.name for e in campaign.experiments()] == ["station-q0-crossing-t20"]
    runs = campaign.runs()
    assert len(runs) == N_PLANNERS * N_REPS and {r.kind for r in runs} == {"closed_loop"}
    config = sim_config(runs[-1])
    assert (config.planner, dict(config.planner_options), config.tracker) == (
        "rrtstar",
        {},
        "pure_pursuit",
    )
    assert config.seed == config.navigator.seed == 4  # seed + repetition 1
    assert config.navigator.replan_period == 2.0
    assert config.navigator.planner_time_limit is None
    # the cap is RRT*'s (A* would count expanded cells against it)
    caps = {r.planner.label: sim_config(r).navigator.planner_max_iterations for r in runs}
    assert caps == {"astar": None, "rrt_pp": 400}
    assert config.geometry.planning_radius == 0.6
    assert (config.scenario, config.n_people, config.time_limit) == ("circle_crossing", 3, 20.0)
    assert config.start == (20.0, 1.5) and config.goal == (20.0, 5.0)


def test_closed_loop_runs_land_in_ompls_database(serial_run):
    db = serial_run.database
    tables = {
        n for (n,) in _rows(db, "SELECT name FROM sqlite_master WHERE type IN ('table', 'view')")
    }
    assert {"experiments", "plannerConfigs", "enums", "runs", "progress"} <= tables
    assert {"bestPlannerConfigs", "bestPlannerConfigsPerExperiment"} <= tables
    assert _rows(db, "SELECT name, kind, crowd_people, timelimit FROM experiments") == [
        ("station-q0-crossing-t20", "closed_loop", 3, 20.0)
    ]
    assert _rows(db, "SELECT value, description FROM enums WHERE name = 'outcome'") == list(
        enumerate(OUTCOME_ENUM)
    )
    per_planner = dict(
        _rows(
            db,
            "SELECT p.name, COUNT(*) FROM runs r "
            "JOIN plannerConfigs p ON p.id = r.plannerid GROUP BY p.name",
        )
    )
    assert per_planner == {"crowdplan_astar": N_REPS, "crowdplan_rrt_pp": N_REPS}
    settings = dict(_rows(db, "SELECT name, settings FROM plannerConfigs"))
    assert "tracker = mpc\n" in settings["crowdplan_astar"]
    assert "tracker = pure_pursuit\n" in settings["crowdplan_rrt_pp"]
    rows = _rows(
        db,
        "SELECT p.name, r.solved, r.status, r.outcome, r.time, r.time_to_goal, "
        "r.solution_length, r.path_length, r.collision, r.people_collisions, "
        "r.min_human_distance, r.time_in_personal_space, r.replans, "
        "r.mpc_solve_time_median, r.mpc_solves, r.people, r.proxemic_violations "
        "FROM runs r JOIN plannerConfigs p ON p.id = r.plannerid",
    )
    assert len(rows) == N_PLANNERS * N_REPS
    outcomes = []
    for (name, solved, status, outcome, t, t_goal, length, driven, collision, hits, d_min,
         personal, replans, solve_med, solves, people, entries) in rows:  # fmt: skip
        outcomes.append(OUTCOME_ENUM[outcome])
        # OMPL's columns agree with the outcome: solved, status 6 / 4 / 8, NULL lengths
        if OUTCOME_ENUM[outcome] == "success":
            assert (solved, status, collision, hits) == (1, 6, 0, 0), name
            assert t == t_goal and 5.0 < t < 20.0
            assert length == driven and 3.5 - 0.3 <= driven < 3.5 * 1.5  # goal tolerance 0.3
        elif OUTCOME_ENUM[outcome] == "timeout":
            assert (solved, status, t, t_goal, length) == (0, 4, 20.0, None, None), name
            assert collision == hits == 0
        else:
            assert (solved, status, collision, t_goal) == (0, 8, 1, None), name
            assert OUTCOME_ENUM[outcome] == "collision"
        assert driven > 0 and 0 <= personal <= t and replans >= 1 and 1 <= people <= 3
        assert d_min is not None and -1 < d_min < 10  # the crossing people do meet the chair
        # time in personal space (a duration) and its entries (a count) agree
        assert (personal > 0) == (entries > 0) and entries <= 10 * people
        if name == "crowdplan_astar":  # the MPC reports its solve times
            assert solve_med > 0 and solves > 0
        else:  # pure pursuit solves nothing
            assert solve_med is None and solves == 0
    assert "success" in outcomes
    # the views rank the two configurations by OMPL's time (here simulated seconds)
    assert len(_rows(db, "SELECT * FROM bestPlannerConfigs")) == N_PLANNERS
    # progress: distance to the goal each simulated second, from 3.5 m down to arrival
    progress = _rows(
        db,
        "SELECT g.runid, r.solved, MIN(g.time), MAX(g.time), MAX(g.distance_to_goal), "
        "MIN(g.distance_to_goal) FROM progress g JOIN runs r ON r.id = g.runid GROUP BY g.runid",
    )
    assert len(progress) == N_PLANNERS * N_REPS
    for _, solved, t0, t1, d_start, d_end in progress:
        assert t0 == 0.0 and t1 > 5.0 and d_start == pytest.approx(3.5, abs=0.05)
        if solved:  # arrived: within the goal tolerance
            assert d_end <= 0.3


def test_records_match_a_direct_simulation(serial_run, campaign_file):
    """The database row of an A* run is what crowdplan.sim.simulate gives for its config."""
    from crowdplan.sim import simulate

    record = next(r for r in serial_run.records if r["log_name"] == "crowdplan_astar")
    spec = next(s for s in load_experiment(campaign_file).runs() if s.key == record["key"])
    metrics = simulate(sim_config(spec), progress=False).metrics
    props = record["properties"]
    assert record["deterministic"] is True
    assert props["time to goal REAL"] == metrics["time_to_goal"]
    assert props["path length REAL"] == metrics["path_length"]
    assert props["min human distance REAL"] == metrics["min_distance_to_people"]
    assert props["time in personal space REAL"] == metrics["personal_space_time"]
    assert props["replans INTEGER"] == metrics["replans"]
    (row,) = _rows(
        serial_run.database,
        "SELECT r.path_length, r.time_in_personal_space FROM runs r "
        "JOIN plannerConfigs p ON p.id = r.plannerid "
        f"WHERE p.name = 'crowdplan_astar' AND r.seed = {spec.seed}",
    )
    assert row == pytest.approx((metrics["path_length"], metrics["personal_space_time"]))


def test_ompls_statistics_script_accepts_the_closed_loop_log(serial_run, tmp_path):
    script = Path(sys.executable).parent / "ompl_benchmark_statistics"
    if not script.exists():
        script = shutil.which("ompl_benchmark_statistics")
    if script is None:
        pytest.skip("ompl_benchmark_statistics is not installed")
    db = tmp_path / "by_script.db"
    done = subprocess.run(
        [str(script), "-d", str(db), *map(str, serial_run.logs)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    query = (
        "SELECT COUNT(*), SUM(solved), SUM(outcome), ROUND(SUM(time_in_personal_space), 6), "
        "ROUND(SUM(min_human_distance), 6) FROM runs"
    )
    assert _rows(db, query) == _rows(serial_run.database, query)


def test_closed_loop_summary_and_plots(serial_run):
    lines = serial_run.table.splitlines()
    assert "personal space [s]" in lines[0] and "MPC solve med [ms]" in lines[0]
    assert len(lines) == 1 + N_PLANNERS
    for line, label in zip(lines[1:], ("astar", "rrt_pp")):
        runs = [r for r in serial_run.records if r["spec"]["planner"]["label"] == label]
        rate = sum(r["properties"]["solved BOOLEAN"] for r in runs) / len(runs)
        assert line.split()[1:4] == [label, str(N_REPS), f"{rate:.0%}"]
    names = sorted(p.name for p in serial_run.plots)
    assert names == [
        "distance_to_goal.png",
        "distributions.png",
        "personal_space.png",
        "success_rate.png",
    ]
    for path in serial_run.plots:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    lines = (serial_run.out_dir / "runs.jsonl").read_text().splitlines()
    stored = [json.loads(line) for line in lines]
    assert len(stored) == N_PLANNERS * N_REPS
    assert all(math.isfinite(r["properties"]["time REAL"]) for r in stored)


_SAME = ("time to goal REAL", "path length REAL", "min human distance REAL", "replans INTEGER")


def _comparable(record: dict) -> tuple:
    props = record["properties"]
    return record["path"], [props[k] for k in _SAME], props["outcome ENUM"]


def test_process_pool_gives_the_serial_rows_for_capped_rrtstar(serial_run, campaign_file, tmp_path):
    report = run_campaign(
        load_experiment(campaign_file),
        tmp_path,
        executor="process",
        workers=2,
        progress=False,
        plots=False,
    )
    serial = {r["key"]: r for r in serial_run.records}
    assert len(report.records) == len(serial) == N_PLANNERS * N_REPS
    for r in report.records:
        assert r["deterministic"] is True, (r["log_name"], r.get("error"))
        assert _comparable(r) == _comparable(serial[r["key"]]), r["log_name"]
    # RRT* planned in the loop more than once (replan_period = 2 s) under its cap
    rrt = [r for r in report.records if r["log_name"] == "crowdplan_rrt_pp"]
    assert len(rrt) == N_REPS and all(r["properties"]["replans INTEGER"] >= 2 for r in rrt)


@pytest.mark.parametrize(
    ("budget", "planner_line", "reproducible"),
    [
        ("planner_time_limit = 0.3", "", False),  # a wall-clock budget reaches every call
        ("planner_time_limit = 0.3", "max_iterations = 400", False),
        ("", "", False),  # RRT*'s own default budget is 1 s of wall clock
        ("", "max_iterations = 400", True),
        ("max_iterations = 400", "", True),
    ],
)
def test_reproducible_is_claimed_only_without_wall_clock_budgets(
    experiment_file, budget, planner_line, reproducible
):
    text = CAMPAIGN.replace("max_iterations = 400\n", planner_line + "\n").replace(
        "time_limit = 20.0\n", f"time_limit = 20.0\n{budget}\n"
    )
    runs = load_experiment(experiment_file(text, name="loop.toml")).runs()
    rrt = next(r for r in runs if r.planner.label == "rrt_pp")
    assert closed_loop_reproducible(sim_config(rrt)) is reproducible


@pytest.mark.slow
def test_closed_loop_on_a_local_dask_cluster_gives_the_same_results(
    serial_run, campaign_file, tmp_path
):
    pytest.importorskip("distributed")
    report = run_campaign(
        load_experiment(campaign_file),
        tmp_path,
        executor="dask",
        workers=2,
        progress=False,
        plots=False,
    )
    first = {r["key"]: r for r in serial_run.records}
    assert len(report.records) == N_PLANNERS * N_REPS
    for r in report.records:  # A* and iteration-capped RRT*: all reproducible
        assert r["deterministic"] is True, (r["log_name"], r.get("error"))
        assert _comparable(r) == _comparable(first[r["key"]]), r["log_name"]


@pytest.mark.parametrize(
    ("old", "new", "field", "reason"),
    [
        ('kind = "closed_loop"', 'kind = "loop"', "kind", "must be 'plan' or 'closed_loop'"),
        ('tracker = "mpc"', 'tracker = "lqr"', "planners[0].tracker", "no tracker named 'lqr'"),
        ('planner = "astar"', 'planner = "astra"', "planners[0].planner", "no planner named"),
        (
            'planner = "astar"',
            'planner = "ompl:RRTConnect"',
            "planners[0].planner",
            "unmodified OMPL planners run only in planning campaigns",
        ),
        ("shortcut = true", 'shortcut = "yes"', "planners[0].options", "must be bool"),
        ('map = "station"', 'map = "nowhere.yaml"', "maps[0].map", "does not exist"),
        ("repetitions = 2", "repetitions = 2.5", "repetitions", "must be an integer"),
        ("seed = 3", "seed = 3\ncrowd_weights = [1.0]", "crowd_weights", "take no crowd weights"),
        ("replan_period = 2.0", "replan_perod = 2.0", "navigator.replan_perod", "unknown field"),
        ("replan_period = 2.0", "seed = 1", "navigator.seed", "each run's seed"),
        ("replan_period = 2.0", 'replan_period = "2"', "navigator.replan_period", "must be"),
        (
            "replan_period = 2.0",
            "replan_period = -2.0",
            "navigator.replan_period",  # the field's own declaration, named at the field
            "must be > 0 s or None, got -2.0",
        ),
        (
            'scenario = "circle_crossing"',
            'scenario = "corridor_flow"',
            "crowds[0].scenario",
            "brings its own map",
        ),
        (
            'scenario = "circle_crossing"',
            'scenario = "corridor_head_on"',
            "crowds[0].scenario",
            "'corridor_head_on' brings its own map",
        ),
        ('scenario = "circle_crossing"', 'scenario = "mob"', "crowds[0].scenario", "no crowd"),
        ('simulator = "orca"', 'simulator = "rvo"', "crowds[0].simulator", "'orca' or"),
        ("people = 3", "people = 3\nseconds = 5.0", "crowds[0].seconds", "unknown field"),
        (
            "time_limit = 20.0",
            "time_limit = 20.0\nmax_iterations = 0",
            "budgets[0].max_iterations",
            "must be >= 1",
        ),
        (
            "max_iterations = 400",
            "max_iterations = -5",
            "planners[1].max_iterations",
            "must be >= 0",
        ),
        (
            "replan_period = 2.0",
            "planner_max_iterations = 100",
            "navigator.planner_max_iterations",
            "budgets[].max_iterations",
        ),
        ("time_limit = 20.0", "time_limit = -1.0", "budgets[0].time_limit", "simulated seconds"),
        (
            'planner = "astar"\noptions = {shortcut = true}',
            'planner = "rrtx"',
            "navigator.replan_period",
            "applies only to a planner, not to planners[0] 'rrtx' (a replanner)",
        ),
        (
            'planner = "rrtstar"',
            'planner = "rrtx"',
            "planners[1].max_iterations",
            "the replanner 'rrtx' makes no planning calls",
        ),
        (
            "replan_period = 2.0",
            "replan_rate = 2.0",
            "navigator.replan_rate",
            "applies only to a replanner, not to planners[0] 'astar' (a planner)",
        ),
        ("goal = [20.0, 5.0]", "goal = [20.0, 0.1]", "maps[0].queries[0]", "in collision"),
    ],
)
def test_bad_closed_loop_fields_name_file_field_and_reason(
    experiment_file, old, new, field, reason
):
    assert old in CAMPAIGN
    path = experiment_file(CAMPAIGN.replace(old, new, 1), name="loop.toml")
    with pytest.raises(ExperimentError) as info:
        load_experiment(path)
    err = info.value
    assert (err.file, err.field) == (str(path), field)
    assert reason in err.reason


def test_planning_budgets_go_to_planners_only(experiment_file):
    """A replanner makes no planning calls: the budget's planner_time_limit, the
    campaign's unknown and the iteration cap go to the planner's navigator only."""
    text = (
        CAMPAIGN.replace('planner = "rrtstar"', 'planner = "rrtx"')
        .replace("max_iterations = 400\n", "")
        .replace("[navigator]\nreplan_period = 2.0\n", "")
        .replace(
            "time_limit = 20.0", "time_limit = 20.0\nmax_iterations = 900\nplanner_time_limit = 0.5"
        )
        .replace("robot_radius = 0.6", 'robot_radius = 0.6\nunknown = "free"')
    )
    runs = load_experiment(experiment_file(text, name="loop.toml")).runs()
    navs = {r.planner.planner: sim_config(r).navigator for r in runs}
    planning = ("planner_time_limit", "planner_max_iterations", "unknown")
    assert [getattr(navs["astar"], k) for k in planning] == [0.5, 900, "free"]
    assert [getattr(navs["rrtx"], k) for k in planning] == [None, None, "occupied"]
    navs["rrtx"].check_loop("replanner")  # the navigator takes it


def test_closed_loop_fields_are_refused_in_planning_campaigns(experiment_file):
    plan = CAMPAIGN.replace('kind = "closed_loop"\n', "")
    with pytest.raises(ExperimentError) as info:
        load_experiment(experiment_file(plan, name="loop.toml"))
    assert info.value.field == "navigator" and "closed-loop" in info.value.reason
    plan = plan.replace("[navigator]\nreplan_period = 2.0\n", "")
    with pytest.raises(ExperimentError) as info:
        load_experiment(experiment_file(plan, name="loop.toml"))
    assert info.value.field == "planners[0].tracker" and "unknown field" in info.value.reason


BLIND = (
    'name = "blind_loop"'
    + _DRIVE
    + """
[[planners]]
planner = "astar"
options = {shortcut = true}
label = "astar_pp"
tracker = "pure_pursuit"

[[crowds]]
label = "blind"
scenario = "circle_crossing"
people = 5
simulator = "orca"
people_see_robot = false

[[budgets]]
time_limit = 20.0
"""
)


def test_a_collision_is_filed_as_a_collision_in_ompls_database(tmp_path):
    """People blind to a pure-pursuit chair (which ignores them) walk into it in both runs:
    OMPL's columns must say so (not solved, status 8: abort, collision 1), never a timeout."""
    path = write_experiment(tmp_path, BLIND, "blind.toml")
    report = run_campaign(load_experiment(path), tmp_path / "out", executor="serial",
                          progress=False, plots=False)  # fmt: skip
    rows = _rows(
        report.database,
        "SELECT r.solved, r.status, r.outcome, r.collision, r.people_collisions, "
        "r.time_to_goal FROM runs r",
    )
    assert len(rows) == 2
    for solved, status, outcome, collision, hits, t_goal in rows:
        assert OUTCOME_ENUM[outcome] == "collision"
        assert (solved, status, collision, t_goal) == (0, 8, 1, None) and hits >= 1
