"""Queries from MovingAI ``.scen`` files: validation, and the optimal length in the database."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest

from crowdplan.bench import run_campaign
from crowdplan.bench.experiment import ExperimentError, load_experiment
from crowdplan.maps.movingai import load_movingai_scenarios, scenarios_by_bucket

DATA = Path(__file__).parent / "data" / "movingai"
ARENA = DATA / "arena.map"
DEN = DATA / "den312d.map.scen"  # another map's scenarios

CAMPAIGN = f"""
name = "arena_scen"
seed = 2
repetitions = 1
robot_radius = 0.0

[[maps]]
map = "{ARENA}"
scen = {{file = "{ARENA}.scen", buckets = [2, 5], count = 2}}

[[planners]]
planner = "astar"

[[planners]]
planner = "rrtstar"
max_iterations = 300

[[budgets]]
time_limit = 2.0
"""
N_QUERIES, N_PLANNERS = 4, 2


def test_queries_come_from_the_chosen_buckets(experiment_file):
    campaign = load_experiment(experiment_file(CAMPAIGN, name="scen.toml"))
    (spec,) = campaign.maps
    by_bucket = scenarios_by_bucket(load_movingai_scenarios(f"{ARENA}.scen"))
    expected = [sc for b in (2, 5) for sc in by_bucket[b][:2]]
    assert [(q.start, q.goal, q.optimal_length, q.bucket) for q in spec.queries] == [
        (sc.start_xy, sc.goal_xy, sc.optimal_length, sc.bucket) for sc in expected
    ]
    assert len(campaign.experiments()) == N_QUERIES


def test_astar_meets_the_published_optimum_in_the_database(experiment_file, tmp_path):
    report = run_campaign(
        load_experiment(experiment_file(CAMPAIGN, name="scen.toml")),
        tmp_path / "out",
        executor="serial",
        progress=False,
        plots=True,
    )
    con = sqlite3.connect(report.database)
    try:
        rows = con.execute(
            "SELECT p.name, e.scen_bucket, e.optimal_length, r.optimal_length, "
            "r.solution_length, r.solved FROM runs r "
            "JOIN plannerConfigs p ON p.id = r.plannerid "
            "JOIN experiments e ON e.id = r.experimentid ORDER BY e.id, p.name"
        ).fetchall()
    finally:
        con.close()
    assert len(rows) == N_QUERIES * N_PLANNERS
    assert sorted({r[1] for r in rows}) == [2, 5]
    for name, _, exp_optimal, optimal, length, solved in rows:
        assert exp_optimal == optimal > 0 and solved == 1
        if name == "crowdplan_astar":  # 8-connected, no corner cutting: MovingAI's optimum
            assert length == pytest.approx(optimal, abs=1e-5)
    header, *lines = report.table.splitlines()
    assert header.split()[-1] == "length/optimal"
    astar = [line for line in lines if line.split()[1] == "astar"]
    assert len(astar) == N_QUERIES and all(line.endswith("1.000 +- 0.000") for line in astar)


@pytest.mark.parametrize(
    ("old", "new", "field", "reason"),
    [
        (f'file = "{ARENA}.scen"', 'file = "absent.scen"', "maps[0].scen.file", "not found"),
        ("buckets = [2, 5]", "buckets = [2, 99]", "maps[0].scen.buckets[1]", "out of range"),
        ("buckets = [2, 5]", "buckets = [-1]", "maps[0].scen.buckets[0]", "has buckets 0..12"),
        ("buckets = [2, 5]", 'buckets = ["two"]', "maps[0].scen.buckets[0]", "an integer"),
        ("buckets = [2, 5]", "buckets = 2", "maps[0].scen.buckets", "must be a list"),
        ("buckets = [2, 5]", "buckets = []", "maps[0].scen.buckets", "at least one"),
        ("count = 2", "count = 11", "maps[0].scen.count", "has 10 scenarios, 11 asked"),
        ("count = 2", "count = 0", "maps[0].scen.count", "must be >= 1"),
        ("count = 2", "count = 2, seed = 1", "maps[0].scen.seed", "unknown field"),
        (f'file = "{ARENA}.scen"', f'file = "{DEN}"', "maps[0].scen.file", "is for a 65 x 81"),
        (f'map = "{ARENA}"', 'map = "station"', "maps[0].scen.file", "cells of 0.05 m"),
    ],
)  # fmt: skip
def test_bad_scen_fields_name_file_field_and_reason(experiment_file, old, new, field, reason):
    assert old in CAMPAIGN
    path = experiment_file(CAMPAIGN.replace(old, new, 1), name="scen.toml")
    with pytest.raises(ExperimentError) as info:
        load_experiment(path)
    assert (info.value.file, info.value.field) == (str(path), field)
    assert reason in info.value.reason


def test_scen_of_another_map_of_the_same_size_is_refused(experiment_file, tmp_path):
    other = tmp_path / "other.map"
    other.write_text(ARENA.read_text())  # same cells, another name
    text = CAMPAIGN.replace(f'map = "{ARENA}"', f'map = "{other}"')
    with pytest.raises(ExperimentError) as info:
        load_experiment(experiment_file(text, name="scen.toml"))
    assert info.value.field == "maps[0].scen.file"
    assert "is for map 'arena.map', not 'other.map'" in info.value.reason


def test_malformed_scen_file_is_named(experiment_file, tmp_path):
    bad = tmp_path / "bad.scen"
    bad.write_text("version 1\n2\tarena.map\t49\t49\t1\t1\n")
    text = CAMPAIGN.replace(f'file = "{ARENA}.scen"', f'file = "{bad}"')
    with pytest.raises(ExperimentError) as info:
        load_experiment(experiment_file(text, name="scen.toml"))
    assert info.value.field == "maps[0].scen.file"
    assert "line 2 has 6 fields, expected 9" in info.value.reason
