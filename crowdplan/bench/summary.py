"""Summaries of a campaign: a text table and PNG plots.

The table has one row per experiment and planner: runs, success rate,
median planning time, and mean +- standard deviation of path length, crowd
cost and total cost over the solved runs; with MovingAI queries (runs that
carry ``optimal length``) also length / optimal. A closed-loop campaign's
table has instead: success rate, runs with a collision, time to goal (of the
successful runs), driven path length, minimum distance to people, time in
personal space, replans and the median MPC solve time (each mean +- sd over
all runs unless said otherwise). The plots:

``success_rate.png``
    share of solved runs per planner, over all experiments;
``cost_over_time.png``
    per experiment, each planner's best cost against time: the median over
    runs (drawn where at least half the runs have a solution) with the
    interquartile band. Unmodified OMPL planners report their own objective,
    path length, not crowdplan's cost (the legend says so);
``distributions.png``
    per experiment, box plots of path length and crowd cost of solved runs;
``personal_space.png``
    time spent in someone's personal space, for closed-loop runs that report
    ``time in personal space`` (plan-only campaigns have none: no file).

Closed-loop campaigns draw ``success_rate.png`` and ``personal_space.png``,
``distance_to_goal.png`` (the median distance to the goal over simulated
time with the interquartile band, instead of the cost over time) and
``distributions.png`` with time to goal, path length, minimum distance to
people and median MPC solve time.

Examples
--------
>>> rec = {"spec": {"experiment": {"name": "e"}, "planner": {"label": "astar"}},
...        "properties": {"solved BOOLEAN": True, "time REAL": 0.2,
...                       "solution length REAL": 10.0, "crowd cost REAL": 1.0,
...                       "solution cost REAL": 11.0}, "progress": []}
>>> print(summary_table([rec, rec]))
experiment  planner  runs  solved  time med [s]  length [m]     crowd cost    total cost
e           astar       2    100%         0.200  10.00 +- 0.00  1.00 +- 0.00  11.00 +- 0.00
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from crowdplan.plotting import save_figure

__all__ = ["group_runs", "is_closed_loop", "summary_rows", "summary_table", "write_plots"]

MAX_PANELS = 12  # experiments drawn per figure; a larger grid is unreadable anyway


def group_runs(records: Sequence[dict[str, Any]]) -> dict[tuple[str, str], list[dict[str, Any]]]:
    """Records by (experiment name, planner label), in first-seen order."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in records:
        groups[(r["spec"]["experiment"]["name"], r["spec"]["planner"]["label"])].append(r)
    return dict(groups)


def _values(runs: Sequence[dict[str, Any]], name: str, solved_only: bool = True) -> np.ndarray:
    out = [
        r["properties"].get(name)
        for r in runs
        if not solved_only or r["properties"].get("solved BOOLEAN")
    ]
    return np.array([v for v in out if v is not None], dtype=float)


def _mean_sd(values: np.ndarray, digits: int = 2) -> str:
    if values.size == 0:
        return "-"
    return f"{values.mean():.{digits}f} +- {values.std():.{digits}f}"


def is_closed_loop(records: Sequence[dict[str, Any]]) -> bool:
    """Whether the records are closed-loop runs (``kind = "closed_loop"``).

    >>> is_closed_loop([{"spec": {"kind": "closed_loop"}}]), is_closed_loop([{"spec": {}}])
    (True, False)
    """
    return any(r["spec"].get("kind") == "closed_loop" for r in records)


def _length_ratios(runs: Sequence[dict[str, Any]]) -> np.ndarray:
    """``solution length / optimal length`` of the solved runs that carry an optimum."""
    out = []
    for r in runs:
        p = r["properties"]
        length, optimal = p.get("solution length REAL"), p.get("optimal length REAL")
        if p.get("solved BOOLEAN") and length is not None and optimal:
            out.append(length / optimal)
    return np.array(out, dtype=float)


def summary_rows(records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One dict per (experiment, planner): the numbers behind :func:`summary_table`."""
    rows = []
    for (exp, label), runs in group_runs(records).items():
        solved = _values(runs, "solved BOOLEAN", solved_only=False)
        times = _values(runs, "time REAL", solved_only=False)
        row: dict[str, Any] = {
            "experiment": exp,
            "planner": label,
            "runs": len(runs),
            "success_rate": float(solved.mean()) if solved.size else 0.0,
            "time_median_s": float(np.median(times)) if times.size else None,
            "length_m": _values(runs, "solution length REAL"),
            "crowd_cost": _values(runs, "crowd cost REAL"),
            "total_cost": _values(runs, "solution cost REAL"),
            "length_ratio": _length_ratios(runs),
        }
        if is_closed_loop(runs):
            solves = _values(runs, "mpc solve time median REAL", False)
            row.update(
                {
                    "collisions": int(_values(runs, "collision BOOLEAN", False).sum()),
                    "time_to_goal_s": _values(runs, "time to goal REAL"),
                    "path_length_m": _values(runs, "path length REAL", False),
                    "min_human_distance_m": _values(runs, "min human distance REAL", False),
                    "personal_space_s": _values(runs, "time in personal space REAL", False),
                    "replans": _values(runs, "replans INTEGER", False),
                    "mpc_solve_median_ms": float(np.median(solves) * 1e3) if solves.size else None,
                }
            )
        rows.append(row)
    return rows


def summary_table(records: Sequence[dict[str, Any]]) -> str:
    """The campaign's summary as an aligned text table (one line per experiment and planner)."""
    if is_closed_loop(records):
        return _closed_loop_table(records)
    rows = summary_rows(records)
    ratios = any(row["length_ratio"].size for row in rows)
    header = [
        "experiment",
        "planner",
        "runs",
        "solved",
        "time med [s]",
        "length [m]",
        "crowd cost",
        "total cost",
    ] + (["length/optimal"] if ratios else [])
    lines = [header]
    for row in rows:
        t = row["time_median_s"]
        lines.append(
            [
                row["experiment"],
                row["planner"],
                str(row["runs"]),
                f"{row['success_rate']:.0%}",
                "-" if t is None else f"{t:.3f}",
                _mean_sd(row["length_m"]),
                _mean_sd(row["crowd_cost"]),
                _mean_sd(row["total_cost"]),
            ]
            + ([_mean_sd(row["length_ratio"], 3)] if ratios else [])
        )
    return _align(lines, right={2, 3, 4})


def _closed_loop_table(records: Sequence[dict[str, Any]]) -> str:
    header = [
        "experiment",
        "planner",
        "runs",
        "success",
        "collided",
        "time to goal [s]",
        "path length [m]",
        "min dist people [m]",
        "personal space [s]",
        "replans",
        "MPC solve med [ms]",
    ]
    lines = [header]
    for row in summary_rows(records):
        solve = row["mpc_solve_median_ms"]
        lines.append(
            [
                row["experiment"],
                row["planner"],
                str(row["runs"]),
                f"{row['success_rate']:.0%}",
                str(row["collisions"]),
                _mean_sd(row["time_to_goal_s"], 1),
                _mean_sd(row["path_length_m"]),
                _mean_sd(row["min_human_distance_m"]),
                _mean_sd(row["personal_space_s"]),
                _mean_sd(row["replans"], 1),
                "-" if solve is None else f"{solve:.1f}",
            ]
        )
    return _align(lines, right={2, 3, 4, 10})


def _align(lines: list[list[str]], right: set[int]) -> str:
    """Columns padded to their widest cell; ``right`` ones right-aligned."""
    header = lines[0]
    widths = [max(len(line[i]) for line in lines) for i in range(len(header))]
    text = []
    for line in lines:
        cells = [
            c.rjust(w) if i in right else c.ljust(w) for i, (c, w) in enumerate(zip(line, widths))
        ]
        text.append("  ".join(cells).rstrip())
    return "\n".join(text)


# ------------------------------------------------------------------- plots
def _labels(records: Sequence[dict[str, Any]]) -> list[str]:
    return list(dict.fromkeys(r["spec"]["planner"]["label"] for r in records))


def _experiments(records: Sequence[dict[str, Any]]) -> list[str]:
    return list(dict.fromkeys(r["spec"]["experiment"]["name"] for r in records))[:MAX_PANELS]


def _grid(n: int, width: float = 4.2, height: float = 3.2) -> tuple[Figure, list[Any]]:
    cols = min(n, 3)
    rows = -(-n // cols)
    fig = Figure(figsize=(width * cols, height * rows), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False).ravel().tolist()
    for ax in axes[n:]:
        ax.set_visible(False)
    return fig, axes[:n]


def plot_success(records: Sequence[dict[str, Any]]) -> Figure:
    """Bar chart: share of solved runs per planner over all experiments."""
    labels = _labels(records)
    rates, counts = [], []
    for label in labels:
        runs = [r for r in records if r["spec"]["planner"]["label"] == label]
        rates.append(np.mean([bool(r["properties"].get("solved BOOLEAN")) for r in runs]))
        counts.append(len(runs))
    fig = Figure(figsize=(max(4.0, 1.1 * len(labels)), 3.4), layout="constrained")
    ax = fig.subplots()
    bars = ax.bar(labels, rates, color="tab:blue")
    for bar, n in zip(bars, counts):
        ax.annotate(
            f"n={n}",
            (bar.get_x() + bar.get_width() / 2, bar.get_height()),
            ha="center",
            va="bottom",
            fontsize=8,
        )
    ax.set_ylim(0, 1.12)
    ax.set_ylabel("success rate")
    ax.tick_params(axis="x", rotation=30)
    ax.set_title("solved runs per planner", fontsize=10)
    return fig


def _step_values(
    samples: Sequence[dict[str, Any]], grid: np.ndarray, name: str = "best cost REAL"
) -> np.ndarray:
    """Progress value ``name`` at each time of ``grid`` (NaN before its first sample)."""
    pts = sorted(
        (s["time REAL"], s.get(name))
        for s in samples
        if s.get("time REAL") is not None and s.get(name) is not None
    )
    out = np.full(grid.shape, np.nan)
    if not pts:
        return out
    times, costs = np.array(pts).T
    idx = np.searchsorted(times, grid, side="right") - 1
    out[idx >= 0] = costs[idx[idx >= 0]]
    return out


def plot_cost_over_time(
    records: Sequence[dict[str, Any]],
    name: str = "best cost REAL",
    ylabel: str = "best cost",
    xlabel: str = "time [s]",
) -> Figure:
    """Per experiment: median of a progress property over time with the interquartile band.

    ``name`` is the progress property: the best cost (planning runs) or the
    distance to the goal (closed-loop runs).
    """
    exps = _experiments(records)
    fig, axes = _grid(len(exps))
    groups = group_runs(records)
    for ax, exp in zip(axes, exps):
        limit = max(
            r["spec"]["experiment"]["budget"]["time_limit"]
            for r in records
            if r["spec"]["experiment"]["name"] == exp
        )
        grid = np.linspace(0.0, limit, 200)
        for label in _labels(records):
            runs = groups.get((exp, label), [])
            series = np.array([_step_values(r["progress"], grid, name) for r in runs])
            if series.size == 0 or np.all(np.isnan(series)):
                continue
            enough = np.mean(~np.isnan(series), axis=0) >= 0.5
            ranked = np.where(np.isnan(series), np.inf, series)  # unsolved: worse than any cost
            with np.errstate(invalid="ignore"):  # inf - inf while interpolating: masked below
                q25, med, q75 = np.percentile(ranked, [25, 50, 75], axis=0)
            q25, med, q75 = (np.where(enough & np.isfinite(q), q, np.nan) for q in (q25, med, q75))
            native = runs[0]["log_name"].startswith("geometric_") and name == "best cost REAL"
            (line,) = ax.plot(grid, med, label=label + (" (length objective)" if native else ""))
            ax.fill_between(
                grid,
                q25,
                q75,
                alpha=0.2,
                color=line.get_color(),
                linewidth=0,
            )
        ax.set_title(exp, fontsize=8)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        if ax.get_lines():
            ax.legend(fontsize=7)
    return fig


_PLAN_PANELS = (("solution length REAL", "path length [m]"), ("crowd cost REAL", "crowd cost"))
_CLOSED_LOOP_PANELS = (
    ("time to goal REAL", "time to goal [s]"),
    ("path length REAL", "driven path length [m]"),
    ("min human distance REAL", "min distance to people [m]"),
    ("mpc solve time median REAL", "median MPC solve time [s]"),
)
_RATIO = "length / optimal"


def plot_distributions(records: Sequence[dict[str, Any]]) -> Figure:
    """Per experiment: box plots of path length and crowd cost of the solved runs.

    With MovingAI queries a third panel shows length / optimal; closed-loop
    runs show time to goal (successful runs), driven length, minimum distance
    to people and median MPC solve time (all runs).
    """
    exps = _experiments(records)
    labels = _labels(records)
    groups = group_runs(records)
    closed = is_closed_loop(records)
    panels: tuple[tuple[str, str], ...] = _CLOSED_LOOP_PANELS if closed else _PLAN_PANELS
    if not closed and _length_ratios(records).size:
        panels = (*panels, (_RATIO, _RATIO))
    width = max(3.5 * len(panels), 1.3 * len(labels) * len(panels))
    fig = Figure(figsize=(width, 3.0 * len(exps)), layout="constrained")
    axes = fig.subplots(len(exps), len(panels), squeeze=False)
    for row, exp in zip(axes, exps):
        for ax, (name, unit) in zip(row, panels):
            solved_only = name in ("time to goal REAL",) or not closed
            data = [
                _length_ratios(groups.get((exp, label), []))
                if name == _RATIO
                else _values(groups.get((exp, label), []), name, solved_only)
                for label in labels
            ]
            shown = [(lab, d) for lab, d in zip(labels, data) if d.size]
            if shown:
                ax.boxplot([d for _, d in shown], tick_labels=[lab for lab, _ in shown])
            ax.set_ylabel(unit)
            ax.set_title(exp, fontsize=8)
            ax.tick_params(axis="x", rotation=30, labelsize=8)
    return fig


def plot_personal_space(records: Sequence[dict[str, Any]]) -> Figure | None:
    """Box plot of ``time in personal space`` per planner; None when no run reports it."""
    name = "time in personal space REAL"
    labels = [
        lab
        for lab in _labels(records)
        if _values(
            [r for r in records if r["spec"]["planner"]["label"] == lab], name, solved_only=False
        ).size
    ]
    if not labels:
        return None
    fig = Figure(figsize=(max(4.0, 1.1 * len(labels)), 3.4), layout="constrained")
    ax = fig.subplots()
    ax.boxplot(
        [
            _values([r for r in records if r["spec"]["planner"]["label"] == lab], name, False)
            for lab in labels
        ],
        tick_labels=labels,
    )
    ax.set_ylabel("time in personal space [s]")
    return fig


def write_plots(records: Sequence[dict[str, Any]], directory: str | Path) -> list[Path]:
    """Write the summary plots as PNG into ``directory``; return the files written."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    if is_closed_loop(records):
        over_time = {
            "distance_to_goal.png": plot_cost_over_time(
                records, "distance to goal REAL", "distance to goal [m]", "simulated time [s]"
            )
        }
    else:
        over_time = {"cost_over_time.png": plot_cost_over_time(records)}
    figures = {
        "success_rate.png": plot_success(records),
        **over_time,
        "distributions.png": plot_distributions(records),
        "personal_space.png": plot_personal_space(records),
    }
    return [save_figure(fig, directory / name) for name, fig in figures.items() if fig is not None]
