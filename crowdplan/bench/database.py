"""Campaign records -> one OMPL log per experiment -> the SQLite database Planner Arena reads.

The database is made by OMPL's own code: ``ompl.tools.readBenchmarkLog``
and ``ompl.tools.computeViews`` from the installed ``ompl`` wheel, the two
functions behind its ``ompl_benchmark_statistics`` console script (which
does the same from the command line: ``ompl_benchmark_statistics -d
campaign.db logs/*.log``). It holds the tables ``experiments`` (one row per
log; the experiment parameters map, query, crowd, weight and budget as
extra columns), ``plannerConfigs`` (name and settings), ``enums`` (the
status descriptions), ``runs`` (one row per run, one column per property),
``progress`` (best cost over time) and the views ``bestPlannerConfigs`` and
``bestPlannerConfigsPerExperiment``.

The database is built in a temporary file next to the destination and
renamed over it, so an existing database is only replaced by a complete one.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import gc
import io
import json
import logging
import os
import socket
import sqlite3
import tempfile
import warnings
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from crowdplan import __version__
from crowdplan.bench.experiment import Campaign, ExperimentSpec
from crowdplan.bench.ompl_log import OUTCOME_ENUM, LogHeader, PlannerBlock, format_log
from crowdplan.core import OutputError
from crowdplan.fileio import atomic_write_text

__all__ = ["build_database", "experiment_logs", "write_logs"]

log = logging.getLogger("crowdplan")


def _ompl_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("ompl")
    except PackageNotFoundError:  # pragma: no cover - ompl is a dependency
        return "unknown"


def _experiment_properties(campaign: Campaign, exp: ExperimentSpec) -> tuple:
    """Experiment parameters: extra columns of ``experiments`` (Planner Arena's parameters)."""
    props: list[tuple[str, str, Any]] = [
        ("campaign", "TEXT", campaign.name),
        ("map", "TEXT", exp.map_label),
        ("query", "INTEGER", exp.query_index),
        ("start_x", "REAL", exp.query.start[0]),
        ("start_y", "REAL", exp.query.start[1]),
        ("goal_x", "REAL", exp.query.goal[0]),
        ("goal_y", "REAL", exp.query.goal[1]),
        ("robot_radius", "REAL", campaign.robot_radius),
        ("crowd", "TEXT", exp.crowd.label),
        ("crowd_scenario", "TEXT", exp.crowd.scenario),
        ("crowd_weight", "REAL", exp.crowd_weight),
        ("time_limit", "REAL", exp.budget.time_limit),
        ("ompl_version", "TEXT", _ompl_version()),
    ]
    if exp.crowd.scenario == "random_destinations" or (
        campaign.kind == "closed_loop" and exp.crowd.scenario != "none"
    ):
        props.append(("crowd_people", "INTEGER", exp.crowd.people))
    if exp.budget.max_iterations is not None:
        props.append(("max_iterations", "INTEGER", exp.budget.max_iterations))
    if campaign.kind == "closed_loop":
        props.append(("kind", "TEXT", campaign.kind))
        if exp.crowd.scenario != "none":
            props.append(("crowd_simulator", "TEXT", exp.crowd.simulator or "orca"))
        if exp.budget.planner_time_limit is not None:
            props.append(("planner_time_limit", "REAL", exp.budget.planner_time_limit))
    if exp.query.optimal_length is not None:
        props.append(("scen_bucket", "INTEGER", exp.query.bucket))
        props.append(("optimal_length", "REAL", exp.query.optimal_length))
    return tuple(props)


SIMPLIFICATION = "simplification time REAL"


def _with_simplification_time(properties: dict[str, Any]) -> dict[str, Any]:
    """``properties`` with OMPL's ``simplification time`` (0 when the run has none).

    OMPL's views rank by ``time + simplification_time`` as soon as the
    ``runs`` table has that column (an OMPL planner run with ``simplify``),
    and ``time + NULL`` is NULL: every run without it would drop out of the
    ranking. crowdplan's planners shortcut inside their planning ``time``.
    """
    return properties if SIMPLIFICATION in properties else {**properties, SIMPLIFICATION: 0.0}


def _blocks(records: Sequence[dict[str, Any]], simplification: bool = False) -> list[PlannerBlock]:
    """Planner blocks in the campaign's planner order; runs in repetition order.

    ``simplification``: give every run a ``simplification time`` (see
    :func:`_with_simplification_time`).
    """
    by_label: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for record in records:
        by_label[record["spec"]["planner"]["label"]].append(record)
    blocks = []
    for runs in by_label.values():
        runs.sort(key=lambda r: r["spec"]["repetition"])
        # OMPL reports its settings per run; they are the same for every run of a config
        settings = tuple(sorted(runs[0]["settings"].items()))
        blocks.append(
            PlannerBlock(
                name=runs[0]["log_name"],
                settings=settings,
                runs=tuple(
                    _with_simplification_time(r["properties"])
                    if simplification
                    else r["properties"]
                    for r in runs
                ),
                progress=tuple(r["progress"] for r in runs),
            )
        )
    return blocks


def experiment_logs(campaign: Campaign, records: Sequence[dict[str, Any]]) -> dict[str, str]:
    """The text of each experiment's OMPL log, by experiment name (all runs must be present)."""
    by_exp: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for record in records:
        by_exp[record["spec"]["experiment"]["name"]].append(record)
    # one run with OMPL's simplification time puts the column in the whole database
    simplification = any(SIMPLIFICATION in r["properties"] for r in records)
    out = {}
    for exp in campaign.experiments():
        runs = by_exp.get(exp.name, [])
        if not runs:
            continue
        first = min(r.get("started", "") or "" for r in runs) or _now()
        header = LogHeader(
            experiment=exp.name,
            library="crowdplan",
            version=__version__,
            host=socket.gethostname().split()[0] or "localhost",
            date=first,
            setup=json.dumps(
                {"campaign": campaign.name, "source": campaign.source, "experiment": _plain(exp)},
                indent=2,
            ),
            cpuinfo=_cpuinfo(runs),
            seed=campaign.seed,
            time_limit=float(exp.budget.time_limit),
            memory_limit=0.0,
            run_count=campaign.repetitions,
            total_time=float(sum(r.get("wall_s") or 0.0 for r in runs)),
            properties=_experiment_properties(campaign, exp),
            enums=(("outcome", OUTCOME_ENUM),) if campaign.kind == "closed_loop" else (),
        )
        out[exp.name] = format_log(header, _blocks(runs, simplification))
    return out


def _plain(exp: ExperimentSpec) -> dict[str, Any]:
    import dataclasses

    return dataclasses.asdict(exp)


def _cpuinfo(runs: Sequence[dict[str, Any]]) -> str:
    from crowdplan.bench.worker import machine_info

    hosts = sorted({str(r.get("host")) for r in runs})
    return f"runs on {', '.join(hosts)}; collected on {machine_info()}"


def _now() -> str:
    return dt.datetime.now().strftime("%Y-%m-%d %H:%M:%S")


def write_logs(logs: dict[str, str], directory: str | Path) -> list[Path]:
    """Write each log as ``<directory>/<experiment>.log`` (atomically); return the paths."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    return [atomic_write_text(directory / f"{name}.log", text) for name, text in logs.items()]


def build_database(db_path: str | Path, logs: Sequence[str | Path]) -> Path:
    """Make the Planner Arena SQLite database from OMPL logs with OMPL's own parser.

    Replaces ``db_path`` (atomically). OMPL's parser prints a line per log
    and planner on stdout; that goes to the debug log here, so a command's
    stdout stays its result.
    """
    from ompl.tools import computeViews, readBenchmarkLog

    db_path = Path(db_path)
    directory = db_path.parent if str(db_path.parent) else Path(".")
    if not directory.is_dir():
        raise OutputError(f"cannot write {db_path}: directory {directory} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{db_path.name}.", suffix=".tmp", dir=directory)
    os.close(fd)
    os.unlink(tmp)  # readBenchmarkLog creates the file itself
    try:
        chatter = io.StringIO()
        with contextlib.redirect_stdout(chatter), warnings.catch_warnings():
            # The parser never closes its connection; newer Pythons warn about that.
            warnings.simplefilter("ignore", ResourceWarning)
            readBenchmarkLog(tmp, [str(p) for p in logs], False)
            computeViews(tmp, False)
            gc.collect()
        log.debug("ompl readBenchmarkLog: %s", chatter.getvalue().strip())
        os.chmod(tmp, 0o644)
        os.replace(tmp, db_path)
    except OSError as exc:
        raise OutputError(f"cannot write {db_path}: {exc.strerror}") from None
    except sqlite3.OperationalError as exc:  # a full disk or a read-only place, met by SQLite
        raise OutputError(f"cannot write {db_path}: {exc}") from None
    finally:
        Path(tmp).unlink(missing_ok=True)
    return db_path
