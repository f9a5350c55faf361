"""Running a campaign: executors (serial, process pool, Dask), resume, progress.

Every executor has the same small interface, :class:`Executor`: a context
manager with ``imap_unordered(fn, items)`` yielding results as they finish.
:func:`run_campaign` sends the runs that are not yet in the results store to
one of them, appends each record to the store as it arrives, and when the
grid is complete writes one OMPL log per experiment, the SQLite database and
the summaries.

Resume
------
``runs.jsonl`` in the output directory holds one JSON record per finished
run, keyed by :attr:`RunSpec.key` (a hash of everything that defines the
run). Each record is appended as one line and ``fsync``-ed before the next is
accepted, so an interrupted campaign loses at most the runs in flight; a
truncated last line (a crash mid-write) is ignored on reading. Running the
same file into the same directory again skips the runs already there. A run
whose spec changed (another budget, option or seed) has another key and runs
again; records that belong to no run of the current file stay in the store
but are left out of logs and summaries.

Determinism across executors
----------------------------
A run depends only on its spec: its seed is in the spec, maps and crowd
layers are rebuilt deterministically on each worker, and each planner seeds
its own generator (OMPL's from the run seed before any OMPL object exists).
So runs that stop on an iteration budget (or that are one-shot, like A*) give
identical paths, lengths, costs and iteration counts on any executor; their
records say ``deterministic = true``. Time-budgeted runs do not (how far a
planner gets in a second depends on the load), and neither do times.

Dask
----
:class:`DaskExecutor` connects to a scheduler address (a cluster spanning
machines; maps given as paths must then be readable on every worker) or, with
no address, starts a ``LocalCluster`` of single-threaded worker processes
bound to ``127.0.0.1`` with no dashboard. Planners hold the GIL, so one thread
per worker keeps their timings honest.
"""

from __future__ import annotations

import json
import logging
import multiprocessing
import os
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Protocol, TypeVar

from crowdplan.bench.experiment import Campaign
from crowdplan.core import InvalidArgument, OutputError

__all__ = [
    "DaskExecutor",
    "Executor",
    "ExecutorName",
    "ProcessExecutor",
    "ResultStore",
    "SerialExecutor",
    "make_executor",
    "run_pending",
]

log = logging.getLogger("crowdplan")

T = TypeVar("T")
R = TypeVar("R")
ExecutorName = Literal["serial", "process", "dask"]


class Executor(Protocol):
    """Runs ``fn`` over items somewhere; results arrive in completion order."""

    def __enter__(self) -> Executor: ...

    def __exit__(self, *exc: object) -> None: ...

    def imap_unordered(self, fn: Callable[[T], R], items: Iterable[T]) -> Iterator[R]:
        """Yield ``fn(item)`` for every item, as each finishes."""
        ...


class SerialExecutor:
    """Everything in the calling process, in order (debugging, tiny campaigns).

    >>> with SerialExecutor() as ex:
    ...     list(ex.imap_unordered(abs, [-1, 2]))
    [1, 2]
    """

    def __enter__(self) -> SerialExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def imap_unordered(self, fn: Callable[[T], R], items: Iterable[T]) -> Iterator[R]:
        for item in items:
            yield fn(item)


class ProcessExecutor:
    """A pool of worker processes on this machine (the default executor).

    Workers start with ``forkserver``: forking a parent that holds OMPL's or
    numba's threads is unsafe, and forkserver children leave through
    ``os._exit``, so nanobind's leak report at interpreter exit never prints.
    At most ``2 * workers`` runs are queued at a time, so an interrupt
    cancels little.
    """

    def __init__(self, workers: int | None = None) -> None:
        self.workers = workers or max(1, (os.cpu_count() or 2) - 1)
        self._pool: ProcessPoolExecutor | None = None

    def __enter__(self) -> ProcessExecutor:
        context = multiprocessing.get_context("forkserver")
        self._pool = ProcessPoolExecutor(self.workers, mp_context=context)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def imap_unordered(self, fn: Callable[[T], R], items: Iterable[T]) -> Iterator[R]:
        if self._pool is None:
            raise RuntimeError("use the executor in a with-block")
        queue = iter(items)
        running: set[Future] = set()
        while True:
            for item in queue:
                running.add(self._pool.submit(fn, item))
                if len(running) >= 2 * self.workers:
                    break
            if not running:
                return
            done, running = wait(running, return_when=FIRST_COMPLETED)
            for future in done:
                yield future.result()


class DaskExecutor:
    """Runs on a Dask distributed cluster: ``address`` of a scheduler, or a local one.

    Parameters
    ----------
    address : str, optional
        ``tcp://host:port`` of a running scheduler. Without it a
        ``LocalCluster(n_workers=workers, threads_per_worker=1,
        processes=True)`` is started on ``127.0.0.1`` (no dashboard) and
        closed on exit.
    workers : int, optional
        Worker processes of the local cluster (default: CPUs - 1).
    """

    def __init__(self, address: str | None = None, workers: int | None = None) -> None:
        self.address = address
        self.workers = workers or max(1, (os.cpu_count() or 2) - 1)
        self._client: Any = None
        self._cluster: Any = None

    def __enter__(self) -> DaskExecutor:
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise InvalidArgument(
                "the dask executor needs dask's distributed scheduler: "
                "pip install 'dask[distributed]'"
            ) from None
        if self.address:
            self._client = Client(self.address)
        else:
            self._cluster = LocalCluster(
                n_workers=self.workers,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",  # never listen beyond this machine
                dashboard_address=None,
                scheduler_port=0,
                worker_dashboard_address=None,
            )
            self._client = Client(self._cluster)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._client is not None:
            self._client.close()
        if self._cluster is not None:
            self._cluster.close()
        self._client = self._cluster = None

    def imap_unordered(self, fn: Callable[[T], R], items: Iterable[T]) -> Iterator[R]:
        if self._client is None:
            raise RuntimeError("use the executor in a with-block")
        from distributed import as_completed

        # pure=False: a run is never "the same computation" as another to Dask's cache
        futures = [self._client.submit(fn, item, pure=False) for item in items]
        for future in as_completed(futures):
            yield future.result()
            future.release()


def make_executor(
    name: ExecutorName = "process", workers: int | None = None, address: str | None = None
) -> Executor:
    """The executor called ``name`` ("serial", "process" or "dask")."""
    if name == "serial":
        return SerialExecutor()
    if name == "process":
        return ProcessExecutor(workers)
    if name == "dask":
        return DaskExecutor(address, workers)
    raise InvalidArgument(f"executor must be 'serial', 'process' or 'dask', got {name!r}")


# ------------------------------------------------------------------- store
@dataclass
class ResultStore:
    """Finished runs' records, one JSON line each, keyed by the run's spec hash.

    >>> import tempfile, pathlib
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "runs.jsonl"
    >>> store = ResultStore(path)
    >>> store.append({"key": "abc", "x": 1})
    >>> "abc" in ResultStore(path), len(ResultStore(path))
    (True, 1)
    """

    path: Path

    def __post_init__(self) -> None:
        self.path = Path(self.path)
        self.records: dict[str, dict[str, Any]] = {}
        if self.path.exists():
            self._read()

    def _read(self) -> None:
        data = self.path.read_bytes()
        cut = data.rfind(b"\n") + 1
        if cut < len(data):
            # Only an interrupted append leaves a last line without its newline:
            # cut it off, so that the next record starts a line of its own.
            log.warning("%s: dropping a truncated last line (an interrupted run)", self.path)
            os.truncate(self.path, cut)
            data = data[:cut]
        for number, line in enumerate(data.decode("utf-8").splitlines(), start=1):
            if not line.strip():
                continue
            try:
                record = json.loads(line)
            except json.JSONDecodeError:
                raise OutputError(f"{self.path}: line {number} is not a JSON record") from None
            self.records[record["key"]] = record

    def __contains__(self, key: str) -> bool:
        return key in self.records

    def __len__(self) -> int:
        return len(self.records)

    def append(self, record: dict[str, Any]) -> None:
        """Add ``record`` durably (one line, flushed and fsync-ed)."""
        line = json.dumps(record, allow_nan=False, separators=(",", ":")) + "\n"
        try:
            with open(self.path, "a", encoding="utf-8") as f:
                f.write(line)
                f.flush()
                os.fsync(f.fileno())
        except OSError as exc:
            raise OutputError(f"cannot append to {self.path}: {exc.strerror}") from None
        self.records[record["key"]] = record


def run_pending(
    campaign: Campaign,
    store: ResultStore,
    executor: Executor,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Run the campaign's runs missing from ``store``; return all its records in grid order."""
    from tqdm import tqdm

    from crowdplan.bench.worker import execute_run

    runs = campaign.runs()
    pending = [spec for spec in runs if spec.key not in store]
    log.info(
        "%d runs, %d already done, %d to run", len(runs), len(runs) - len(pending), len(pending)
    )
    bar = tqdm(
        total=len(runs),
        initial=len(runs) - len(pending),
        desc=campaign.name,
        unit="run",
        disable=not progress,
        dynamic_ncols=True,
    )
    with bar, executor:
        for record in executor.imap_unordered(execute_run, pending):
            store.append(_finite(record))
            bar.update(1)
    return [store.records[spec.key] for spec in runs]


def _finite(obj: Any) -> Any:
    """JSON-safe copy: non-finite floats become None (NULL in the database as well)."""
    if isinstance(obj, float):
        return obj if obj == obj and abs(obj) != float("inf") else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite(v) for v in obj]
    return obj
