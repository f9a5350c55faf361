"""Planner-comparison campaigns: experiment files, parallel runs, OMPL logs, SQLite, plots.

One call runs a campaign end to end (what ``crowdplan bench`` does)::

    report = run_bench("examples/bench_station.toml", "bench-out")
    print(report.table)

and leaves in the output directory:

``runs.jsonl``
    one record per finished run (the resume store);
``logs/<experiment>.log``
    one OMPL benchmark log per experiment (planning runs or, with
    ``kind = "closed_loop"``, closed-loop episodes with their metrics as run
    properties);
``<campaign>.db``
    the SQLite database of all logs, made by OMPL's own parser (Planner
    Arena opens it);
``plots/*.png``
    success rate, cost over time, path length and crowd cost distributions
    (closed-loop campaigns: success rate, distance to the goal over time,
    time in personal space, time to goal, driven length, distance to people
    and MPC solve times);
``summary.txt``
    the table printed by the command.

Modules: :mod:`~crowdplan.bench.experiment` (the file schema and its
validation), :mod:`~crowdplan.bench.runner` (executors and resume),
:mod:`~crowdplan.bench.worker` (one run), :mod:`~crowdplan.bench.ompl_log`
(the log writer), :mod:`~crowdplan.bench.database`,
:mod:`~crowdplan.bench.summary`.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from crowdplan.bench.experiment import Campaign, ExperimentError, load_experiment
from crowdplan.bench.runner import ExecutorName, ResultStore, make_executor, run_pending
from crowdplan.core import InvalidArgument, OutputError

__all__ = ["BenchReport", "ExperimentError", "load_experiment", "run_bench", "run_campaign"]

log = logging.getLogger("crowdplan")


@dataclass(frozen=True)
class BenchReport:
    """What a campaign produced."""

    campaign: str
    out_dir: Path
    database: Path
    logs: tuple[Path, ...]
    plots: tuple[Path, ...]
    table: str
    runs: int
    new_runs: int
    records: tuple[dict[str, Any], ...] = field(repr=False, default=())

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (paths as strings, no records)."""
        return {
            "status": "ok",
            "campaign": self.campaign,
            "out_dir": str(self.out_dir),
            "database": str(self.database),
            "logs": [str(p) for p in self.logs],
            "plots": [str(p) for p in self.plots],
            "runs": self.runs,
            "new_runs": self.new_runs,
        }


def run_campaign(
    campaign: Campaign,
    out_dir: str | os.PathLike[str],
    *,
    executor: ExecutorName = "process",
    workers: int | None = None,
    dask_address: str | None = None,
    restart: bool = False,
    progress: bool = True,
    plots: bool = True,
) -> BenchReport:
    """Run a validated campaign into ``out_dir`` (resuming what is there); see :func:`run_bench`."""
    from crowdplan.bench.database import build_database, experiment_logs, write_logs
    from crowdplan.bench.summary import summary_table, write_plots
    from crowdplan.fileio import atomic_write_text

    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create output directory {out}: {exc.strerror}") from None
    store_path = out / "runs.jsonl"
    if restart:
        store_path.unlink(missing_ok=True)
    store = ResultStore(store_path)
    mine = {spec.key for spec in campaign.runs()}
    foreign = [key for key in store.records if key not in mine]
    if foreign:  # another campaign's runs (or a changed file's): never mix them in
        raise OutputError(
            f"{out} holds {len(foreign)} runs that are not campaign {campaign.name!r}'s (another "
            "experiment file, or this one changed): use another output folder, or --restart to "
            "drop them"
        )
    before = sum(key in store for key in mine)
    records = run_pending(campaign, store, make_executor(executor, workers, dask_address), progress)
    logs = write_logs(experiment_logs(campaign, records), out / "logs")
    database = build_database(out / f"{campaign.name}.db", logs)
    table = summary_table(records)
    atomic_write_text(out / "summary.txt", table + "\n")
    pngs = write_plots(records, out / "plots") if plots else []
    return BenchReport(
        campaign.name,
        out,
        database,
        tuple(logs),
        tuple(pngs),
        table,
        len(records),
        len(records) - before,
        tuple(records),
    )


def run_bench(
    experiment_file: str | os.PathLike[str],
    out_dir: str | os.PathLike[str] | None = None,
    *,
    executor: ExecutorName = "process",
    workers: int | None = None,
    dask_address: str | None = None,
    restart: bool = False,
    progress: bool = True,
    plots: bool = True,
) -> BenchReport:
    """Validate an experiment file, run its campaign, write logs, database, table and plots.

    Parameters
    ----------
    experiment_file : path
        A ``.toml`` / ``.yaml`` campaign (schema in :mod:`crowdplan.bench.experiment`).
        It is validated completely before any run starts.
    out_dir : path, optional
        Output directory (default ``bench-<campaign name>`` in the working
        directory). Runs already recorded there are not run again.
    executor : {"process", "dask", "serial"}
        Where runs execute: a process pool on this machine (default), a Dask
        cluster (``dask_address``, or a local cluster on 127.0.0.1), or this process.
    workers : int, optional
        Worker processes (process pool or local Dask cluster); default CPUs - 1.
    dask_address : str, optional
        Scheduler address of an existing Dask cluster.
    restart : bool
        Forget the recorded runs and run everything again.
    progress : bool
        Show a progress bar on stderr.
    plots : bool
        Write the PNG plots.

    Raises
    ------
    ExperimentError
        The file is invalid (exit code 17); nothing has run.
    InvalidArgument
        ``workers`` is not a whole number >= 1 (exit code 14); nothing has run.
    OutputError
        An output cannot be written.
    """
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
    ):
        raise InvalidArgument(f"workers must be a whole number >= 1, got {workers!r}")
    campaign = load_experiment(experiment_file)
    out = Path(out_dir) if out_dir is not None else Path(f"bench-{campaign.name}")
    return run_campaign(
        campaign,
        out,
        executor=executor,
        workers=workers,
        dask_address=dask_address,
        restart=restart,
        progress=progress,
        plots=plots,
    )
