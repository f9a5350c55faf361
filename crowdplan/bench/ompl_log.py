"""A pure-Python writer of OMPL benchmark logs (what ``ompl::tools::Benchmark`` writes).

The format is read back by OMPL's own ``ompl_benchmark_statistics``
(``ompl.tools.readBenchmarkLog``) into the SQLite database that Planner Arena
shows. Its traps, found by running that parser (OMPL's
``py-bindings/ompl/_benchmark_statistics.py``) on hand-written logs, each handled here:

* the library name on the first line is one token, and only the last token
  of ``Experiment <name>`` is kept, so names may not contain whitespace;
* every run value is followed by ``"; "``, *including the last* (the parser
  splits on ``"; "`` and drops the final piece);
* non-finite and missing values are written empty, which the parser stores
  as NULL (it would keep ``-inf`` as text);
* property names end in their SQL type (``REAL``, ``INTEGER``, ``BOOLEAN``,
  ``ENUM``); spaces become underscores in the column names;
* progress samples are ``v,`` per value and ``;`` per sample, and a progress
  block must include ``time REAL`` (the primary key is (run, time), so
  samples at a repeated time are dropped here rather than by the parser);
* the status enum uses OMPL's ten descriptions, so that databases mixing
  OMPL's logs and ours agree (the first writer of an enum wins); further
  enums (closed-loop runs' ``outcome``) follow it, each ``name|desc0|desc1...``,
  and a run property ``<name> ENUM`` stores the index.

Examples
--------
>>> block = PlannerBlock(
...     "crowdplan_astar", (("shortcut", "1"),),
...     runs=({"time REAL": 0.5, "solved BOOLEAN": True, "solution length REAL": math.inf},),
... )
>>> header = LogHeader("demo", time_limit=1.0, run_count=1, host="h", date="2026-01-01 00:00:00")
>>> text = format_log(header, [block])
>>> print(text.split("1 planners\\n")[1].split("1 runs")[0], end="")
crowdplan_astar
1 common properties
shortcut = 1
3 properties for each run
solution length REAL
solved BOOLEAN
time REAL
>>> text.splitlines()[-2:]  # inf is NULL; "; " after every value, the last one too
['; 1; 0.5; ', '.']
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "OUTCOME_ENUM",
    "STATUS",
    "STATUS_ENUM",
    "LogHeader",
    "PlannerBlock",
    "format_log",
    "format_value",
]

# ompl::base::PlannerStatus, in OMPL's own words; 8 (ABORT) and 9 (INFEASIBLE)
# are "Unknown status" because PlannerStatus::asString has no case for them.
STATUS_ENUM = (
    "Unknown status",
    "Invalid start",
    "Invalid goal",
    "Unrecognized goal type",
    "Timeout",
    "Approximate solution",
    "Exact solution",
    "Crash",
    "Unknown status",
    "Unknown status",
)
STATUS = {
    "unknown": 0,
    "invalid_start": 1,
    "invalid_goal": 2,
    "timeout": 4,
    "approximate": 5,
    "exact": 6,
    "crash": 7,
    "abort": 8,
    "infeasible": 9,
}
# closed-loop runs' "outcome" enum (index = value stored in the runs table)
OUTCOME_ENUM = ("success", "collision", "timeout", "no_path", "crash")
_TYPES = ("REAL", "INTEGER", "BOOLEAN", "ENUM")
_PROPERTY_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_ .]* (REAL|INTEGER|BOOLEAN|ENUM)$")
_TOKEN_RE = re.compile(r"^\S+$")


@dataclass(frozen=True)
class LogHeader:
    """The experiment-level part of a log.

    ``properties`` are ``(name, SQL type, value)`` experiment parameters;
    Planner Arena shows them as the experiment's parameters.
    """

    experiment: str
    library: str = "crowdplan"
    version: str = "0.0.0"
    host: str = "localhost"
    date: str = "1970-01-01 00:00:00"
    setup: str = ""
    cpuinfo: str | None = None
    seed: int = 0
    time_limit: float = 0.0
    memory_limit: float = 0.0
    run_count: int | None = None
    total_time: float = 0.0
    properties: tuple[tuple[str, str, Any], ...] = ()
    enums: tuple[tuple[str, tuple[str, ...]], ...] = ()  # besides "status"


@dataclass(frozen=True)
class PlannerBlock:
    """One planner configuration in one experiment.

    ``runs`` map ``"<name> <TYPE>"`` to a value; runs may report different
    properties (the block lists their union, missing values become NULL).
    ``progress`` holds, per run, samples mapping ``"<name> <TYPE>"`` to a
    value, one of which is ``"time REAL"``; leave it empty for no progress block.
    """

    name: str
    settings: tuple[tuple[str, str], ...] = ()
    runs: tuple[Mapping[str, Any], ...] = ()
    progress: tuple[Sequence[Mapping[str, Any]], ...] = field(default=())


def format_value(value: Any) -> str:
    """One value as OMPL writes it: booleans 0/1, non-finite or None empty (NULL).

    >>> [format_value(v) for v in (True, 3, 0.1, float("nan"), -math.inf, None)]
    ['1', '3', '0.1', '', '', '']
    """
    if value is None:
        return ""
    if isinstance(value, bool):
        return str(int(value))
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ""
    text = str(value).strip()
    if text.lower() in ("nan", "inf", "-inf", "+inf"):
        return ""
    if ";" in text or "," in text or "\n" in text:
        raise ValueError(f"a log value may not contain ';', ',' or a newline: {text!r}")
    return text


def _check_property(name: str) -> None:
    if not _PROPERTY_RE.match(name):
        raise ValueError(
            f"property {name!r} must be '<words> <TYPE>' with TYPE in {', '.join(_TYPES)}"
        )


def _header_lines(h: LogHeader) -> list[str]:
    for what, token in (
        ("library", h.library),
        ("version", h.version),
        ("experiment", h.experiment),
        ("host", h.host),
    ):
        if not _TOKEN_RE.match(token):
            raise ValueError(f"the {what} name must be one token without spaces, got {token!r}")
    lines = [f"{h.library} version {h.version}", f"Experiment {h.experiment}"]
    lines.append(f"{len(h.properties)} experiment properties")
    for name, kind, value in h.properties:
        if not re.match(r"^[A-Za-z_][A-Za-z0-9_]*$", name) or kind not in (
            "REAL",
            "INTEGER",
            "TEXT",
        ):
            raise ValueError(f"experiment property {name!r} {kind!r}: need an identifier and type")
        text = format_value(value)
        if " = " in text:
            raise ValueError(f"experiment property {name} value may not contain ' = ': {text!r}")
        lines.append(f"{name} {kind} = {text}")
    lines += [f"Running on {h.host}", f"Starting at {h.date}"]
    for text in (h.setup, h.cpuinfo):
        if text is None:
            continue
        if any(line.startswith("|>>>") for line in text.splitlines()):
            raise ValueError("setup text may not contain a line starting with '|>>>'")
        lines += ["<<<|", *text.rstrip("\n").splitlines(), "|>>>"]
    lines += [f"{h.seed} is the random seed", f"{h.time_limit!r} seconds per run"]
    lines.append(f"{h.memory_limit!r} MB per run")
    if h.run_count is not None:
        lines.append(f"{h.run_count} runs per planner")
    enums = (("status", STATUS_ENUM), *h.enums)
    lines.append(f"{h.total_time!r} seconds spent to collect the data")
    lines.append(f"{len(enums)} enum type" + ("s" if len(enums) > 1 else ""))
    for name, descriptions in enums:
        words = (name, *descriptions)
        if not _TOKEN_RE.match(name) or any("|" in w or "\n" in w or not w for w in words):
            raise ValueError(f"enum {name!r}: one-token name, descriptions without '|': {words}")
        lines.append("|".join(words))
    return lines


def _block_lines(block: PlannerBlock) -> list[str]:
    if not block.name.strip() or "\n" in block.name:
        raise ValueError(f"planner name must be one non-empty line, got {block.name!r}")
    lines = [block.name, f"{len(block.settings)} common properties"]
    lines += [f"{k} = {v}" for k, v in sorted(block.settings)]
    names = sorted({name for run in block.runs for name in run})
    for name in names:
        _check_property(name)
    lines.append(f"{len(names)} properties for each run")
    lines += names
    lines.append(f"{len(block.runs)} runs")
    lines += ["".join(f"{format_value(run.get(n))}; " for n in names) for run in block.runs]
    if any(block.progress):
        lines += _progress_lines(block)
    lines.append(".")
    return lines


def _progress_lines(block: PlannerBlock) -> list[str]:
    if len(block.progress) != len(block.runs):
        raise ValueError(
            f"{block.name}: {len(block.progress)} progress series for {len(block.runs)} runs"
        )
    names = sorted({name for series in block.progress for sample in series for name in sample})
    if "time REAL" not in names:
        raise ValueError(f"{block.name}: progress properties must include 'time REAL'")
    for name in names:
        _check_property(name)
    lines = [f"{len(names)} progress properties for each run", *names, f"{len(block.runs)} runs"]
    for series in block.progress:
        by_time: dict[str, str] = {}
        for sample in series:  # one sample per time (the table's primary key), the last wins
            by_time[format_value(sample["time REAL"])] = "".join(
                f"{format_value(sample.get(n))}," for n in names
            )
        lines.append("".join(f"{row};" for t, row in by_time.items() if t))
    return lines


def format_log(header: LogHeader, blocks: Sequence[PlannerBlock]) -> str:
    """The text of one OMPL benchmark log: one experiment, its planner blocks."""
    lines = _header_lines(header)
    lines.append(f"{len(blocks)} planners")
    for block in blocks:
        lines += _block_lines(block)
    return "\n".join(lines) + "\n"
