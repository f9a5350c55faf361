"""The OMPL log writer, read back by OMPL's own parser (``ompl.tools.readBenchmarkLog``)."""

from __future__ import annotations

import math
import sqlite3

import pytest

from crowdplan.bench.database import build_database
from crowdplan.bench.ompl_log import STATUS_ENUM, LogHeader, PlannerBlock, format_log


def _log(tmp_path, blocks, **header):
    text = format_log(
        LogHeader("room-q0-w5", version="0.1.0", seed=7, time_limit=1.5, run_count=2, **header),
        blocks,
    )
    path = tmp_path / "e.log"
    path.write_text(text)
    return path, text


def test_values_survive_ompls_parser(tmp_path):
    runs = (
        {"time REAL": 0.25, "solved BOOLEAN": True, "status ENUM": 6, "crowd cost REAL": 1.5},
        {"time REAL": 1.5, "solved BOOLEAN": False, "status ENUM": 4, "crowd cost REAL": math.inf},
    )
    progress = (
        [{"time REAL": 0.1, "best cost REAL": 9.0}, {"time REAL": 0.2, "best cost REAL": 8.0}],
        [],
    )
    blocks = [
        PlannerBlock("crowdplan_rrtstar", (("range", "2"),), runs, progress),
        PlannerBlock("geometric_RRTConnect", (), ({"time REAL": 0.01, "solved BOOLEAN": 1},)),
    ]
    path, text = _log(tmp_path, blocks, properties=(("crowd_weight", "REAL", 5.0),))
    assert "\n1.5; 1; 6; 0.25; \n" in text  # sorted columns, "; " after the last value too
    db = build_database(tmp_path / "e.db", [path])
    con = sqlite3.connect(db)
    try:
        exp = con.execute(
            "SELECT name, version, seed, timelimit, runcount, crowd_weight FROM experiments"
        ).fetchall()
        assert exp == [("room-q0-w5", "crowdplan 0.1.0", "7", 1.5, 2, 5.0)]
        rows = con.execute(
            "SELECT p.name, r.time, r.solved, r.status, r.crowd_cost FROM runs r "
            "JOIN plannerConfigs p ON p.id = r.plannerid ORDER BY r.id"
        ).fetchall()
        assert rows == [
            ("crowdplan_rrtstar", 0.25, 1, 6, 1.5),
            ("crowdplan_rrtstar", 1.5, 0, 4, None),  # inf -> NULL, not text
            ("geometric_RRTConnect", 0.01, 1, None, None),
        ]
        prog = con.execute("SELECT runid, time, best_cost FROM progress ORDER BY time").fetchall()
        assert prog == [(1, 0.1, 9.0), (1, 0.2, 8.0)]
        enums = con.execute("SELECT description FROM enums ORDER BY value").fetchall()
        assert tuple(d for (d,) in enums) == STATUS_ENUM
        assert con.execute("SELECT COUNT(*) FROM bestPlannerConfigs").fetchone() == (2,)
    finally:
        con.close()


def test_repeated_progress_time_is_written_once(tmp_path):
    series = [{"time REAL": 0.1, "best cost REAL": 9.0}, {"time REAL": 0.1, "best cost REAL": 8.0}]
    block = PlannerBlock("p", (), ({"time REAL": 0.2},), (series,))
    _, text = _log(tmp_path, [block])
    assert "\n8.0,0.1,;\n" in text and "9.0" not in text.split("progress properties")[1]


@pytest.mark.parametrize(
    ("header", "block", "match"),
    [
        ({"experiment": "two words"}, PlannerBlock("p"), "one token"),
        ({}, PlannerBlock("p", runs=({"time": 1.0},)), "TYPE"),
        (
            {},
            PlannerBlock("p", runs=({"time REAL": 1.0},), progress=([{"cost REAL": 1}],)),
            "time REAL",
        ),
        ({}, PlannerBlock("p", runs=({"note INTEGER": "a;b"},)), "may not contain"),
    ],
)
def test_writer_refuses_what_the_parser_would_garble(header, block, match):
    fields = {"experiment": "e", **header}
    with pytest.raises(ValueError, match=match):
        format_log(LogHeader(**fields), [block])


def test_a_full_disk_while_the_database_is_built_is_an_output_error(tmp_path, monkeypatch):
    """SQLite reports a full disk as sqlite3.OperationalError: it must reach the user as
    OutputError (exit 15) naming the file, and leave neither the database nor a temporary."""
    import ompl.tools

    from crowdplan.core import OutputError

    path, _ = _log(tmp_path, [PlannerBlock("crowdplan_astar", (), ({"time REAL": 0.1},))])

    def full(*args, **kwargs):
        raise sqlite3.OperationalError("database or disk is full")

    monkeypatch.setattr(ompl.tools, "readBenchmarkLog", full)
    with pytest.raises(OutputError, match=r"cannot write .*e\.db: database or disk is full"):
        build_database(tmp_path / "e.db", [path])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["e.log"]
