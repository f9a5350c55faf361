"""Experiment files: the schema, and bad files rejected with the file, the field and the reason."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from crowdplan.bench import run_bench
from crowdplan.bench.experiment import ExperimentError, load_experiment, random_queries
from tests.conftest import octile_room

ROOM = octile_room(30, 20, 14)
ROOM_FILES = {"room.map": ROOM}

GOOD = """
name = "room"
seed = 3
repetitions = 2
robot_radius = 0.4
crowd_weights = [2.0, 5.0]

[[maps]]
map = "room.map"
queries = [{start = [3.5, 16.5], goal = [26.5, 16.5]}]
random_queries = {count = 2, seed = 1, min_distance = 8.0}

[[planners]]
planner = "astar"

[[planners]]
planner = "rrtstar"
label = "rrt_fast"
options = {range = 2.0}

[[planners]]
planner = "ompl:RRTConnect"

[[crowds]]
scenario = "none"

[[crowds]]
label = "rush"
scenario = "random_destinations"
people = 5

[[budgets]]
time_limit = 0.5
max_iterations = 200
"""


def test_good_file_expands_into_the_grid(experiment_file):
    c = load_experiment(experiment_file(GOOD, files=ROOM_FILES))
    assert [p.log_name for p in c.planners] == [
        "crowdplan_astar",
        "crowdplan_rrt_fast",
        "geometric_RRTConnect",
    ]
    # 3 queries x (no crowd: one weight + crowd: two weights) x 1 budget
    assert len(c.experiments()) == 3 * 3
    runs = c.runs()
    assert len(runs) == 9 * 3 * 2
    assert len({r.key for r in runs}) == len(runs)
    assert {r.seed for r in runs} == {3, 4}
    assert Path(c.maps[0].map).is_absolute()  # relative to the file, usable by any worker
    names = [e.name for e in c.experiments()]
    assert names[0] == "room-q0-nocrowd-w0-t0.5-i200" and len(set(names)) == len(names)
    # the same file gives the same keys (resume depends on it)
    again = load_experiment(experiment_file(GOOD, files=ROOM_FILES))
    assert [r.key for r in again.runs()] == [r.key for r in runs]


def test_yaml_file_is_the_same_campaign(experiment_file):
    import tomllib

    import yaml

    data = tomllib.loads(textwrap.dedent(GOOD))
    path = experiment_file(yaml.safe_dump(data), "c.yaml", files=ROOM_FILES)
    assert [r.key for r in load_experiment(path).runs()] == [
        r.key for r in load_experiment(experiment_file(GOOD, files=ROOM_FILES)).runs()
    ]


@pytest.mark.parametrize(
    ("old", "new", "field", "reason"),
    [
        (
            'planner = "astar"',
            'planner = "astra"',
            "planners[0].planner",
            "no planner named 'astra'",
        ),
        ('map = "room.map"', 'map = "nowhere.map"', "maps[0].map", "does not exist"),
        ("repetitions = 2", 'repetitions = "two"', "repetitions", "must be an integer"),
        ("time_limit = 0.5", "time_limit = -1.0", "budgets[0].time_limit", "must be > 0"),
        ("range = 2.0", 'range = "far"', "planners[1].options", "must be > 0 metres or None"),
        ("range = 2.0", "rnage = 2.0", "planners[1].options", "no option(s) ['rnage']"),
        ("seed = 3", "sead = 3", "sead", "unknown field"),
        ("people = 5", "people = 5.5", "crowds[1].people", "must be an integer"),
        ('"ompl:RRTConnect"', '"ompl:RRTFoo"', "planners[2].planner", "no OMPL geometric planner"),
        ('"ompl:RRTConnect"', '"ompl:PRM"', "planners[2].planner", "deadlock"),
        ("goal = [26.5, 16.5]", "goal = [15.5, 16.5]", "maps[0].queries[0]", "in collision"),
        ("goal = [26.5, 16.5]", "goal = [26.5]", "maps[0].queries[0].goal", "must be [x, y]"),
        ('label = "rrt_fast"', 'label = "astar"', "planners[1].label", "used twice"),
        ('name = "room"', 'name = "my room"', "name", "letters, digits"),
    ],
)
def test_bad_fields_name_file_field_and_reason(experiment_file, old, new, field, reason):
    assert old in GOOD
    path = experiment_file(GOOD.replace(old, new, 1), files=ROOM_FILES)
    with pytest.raises(ExperimentError) as info:
        load_experiment(path)
    err = info.value
    assert err.file == str(path)
    assert err.field == field
    assert reason in err.reason
    assert str(err).startswith(f"{path}: {field}: ")
    assert err.exit_code == 17


def test_syntax_error_and_missing_file(experiment_file, tmp_path):
    with pytest.raises(ExperimentError, match=r"\(syntax\): not valid TOML"):
        load_experiment(experiment_file("name = \n", files=ROOM_FILES))
    with pytest.raises(ExperimentError, match="no such file"):
        load_experiment(tmp_path / "absent.toml")


def test_bad_file_is_rejected_before_any_run(experiment_file, tmp_path):
    path = experiment_file(GOOD.replace('planner = "astar"', 'planner = "nope"'), files=ROOM_FILES)
    out = tmp_path / "out"
    with pytest.raises(ExperimentError):
        run_bench(path, out, executor="serial", progress=False)
    assert not out.exists()


def test_random_queries_are_seeded_and_connected(experiment_file):
    from crowdplan.maps.bundled import load_map
    from crowdplan.planners.base import Problem

    grid = load_map(str(experiment_file(GOOD, files=ROOM_FILES).parent / "room.map"))
    qs = random_queries(grid, 5, seed=2, min_distance=10.0, robot_radius=0.4)
    assert qs == random_queries(grid, 5, seed=2, min_distance=10.0, robot_radius=0.4)
    assert qs != random_queries(grid, 5, seed=3, min_distance=10.0, robot_radius=0.4)
    for q in qs:
        Problem(grid, q.start, q.goal, robot_radius=0.4).check_endpoints()
    with pytest.raises(ValueError, match="apart"):
        random_queries(grid, 1, seed=0, min_distance=100.0)
