"""``crowdplan bench``: a planner-comparison campaign from an experiment file."""

from __future__ import annotations

import argparse
from typing import Any

from crowdplan.cli.common import add_command, emit


def run_bench(args: argparse.Namespace) -> int:
    from crowdplan.bench import run_bench as run_campaign_file

    report = run_campaign_file(
        args.experiment,
        args.out,
        executor=args.executor,
        workers=args.workers,
        dask_address=args.dask_address,
        restart=args.restart,
        progress=not args.quiet,
        plots=not args.no_plots,
    )
    if args.json:
        emit(report.to_dict())
    else:
        print(report.table)
    return 0


def add_parser(sub: Any) -> None:
    p = add_command(
        sub,
        "bench",
        help="run a planner-comparison campaign (OMPL benchmark logs + Planner Arena database)",
        description="Run every planner of an experiment file (TOML or YAML: maps, queries, "
        "planners, crowds, weights, budgets, repetitions) on a process pool, a Dask cluster "
        "or serially; write OMPL benchmark logs, the SQLite database Planner Arena reads, a "
        "summary table and plots. An interrupted campaign resumes where it stopped.",
    )
    p.add_argument("experiment", help="experiment file (.toml, .yaml); see examples/")
    p.add_argument("--out", default=None, help="output folder (default bench-<name>)")
    p.add_argument(
        "--executor",
        choices=("process", "dask", "serial"),
        default="process",
        help="where runs execute: a process pool here, a Dask cluster, or this process "
        "(default %(default)s)",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="worker processes, >= 1 (default: the CPUs less one)",
    )
    p.add_argument("--dask-address", default=None, help="scheduler address of a Dask cluster")
    p.add_argument("--restart", action="store_true", help="discard finished runs and start over")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(run=run_bench)
