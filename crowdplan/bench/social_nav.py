"""The social-navigation campaign of issue 6: run settings, one run, per-cell summary.

``benchmarks/social_nav.py`` runs the campaign (its docstring describes the
scenarios, methods and measures); ``benchmarks/social_nav_dev.py`` reruns
chosen keys with changed RRTX rules.  Both take the settings from here, so a
run is the same function of its key ``(scenario, people, seed, method)``
wherever it is made.

Examples
--------
>>> from crowdplan.bench.social_nav import run_config
>>> cfg = run_config("crossing", 5, 0, "astar_people")
>>> cfg.planner, cfg.n_people, cfg.navigator.replan_period
('astar', 5, 0.2)
"""

from __future__ import annotations

import math
import sys
import time
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from crowdplan.core import InvalidArgument
from crowdplan.maps.grid import OccupancyGrid
from crowdplan.navigation import NavigatorConfig
from crowdplan.sim import SimConfig, simulate
from crowdplan.tracking import WheelchairMPC, WheelchairParams

__all__ = [
    "CROWDNAV_ROOM",
    "CROWDNAV_SCENARIOS",
    "METHODS",
    "PEOPLE",
    "PEOPLE_PLANES",
    "REPLAY_DATA",
    "REPLAY_SCENARIOS",
    "RRTX_OPTIONS",
    "SCENARIOS",
    "common_rows",
    "other_methods",
    "paired_changes",
    "print_paired",
    "print_table",
    "replay_time_ratios",
    "room",
    "run_config",
    "run_key",
    "run_one",
    "summarise",
]

SCENARIOS = ("crossing", "head_on", "circle")
#: CrowdNav's protocol (Chen et al. 2019): an open room, the chair from (0, -4) to (0, 4),
#: people on a 4 m circle walking to the opposite point, or crossing a 10 m square.
CROWDNAV_SCENARIOS = ("crowdnav_circle", "crowdnav_square")
#: Recorded crowds: ``replay_SCENE`` replays episode ``seed`` of an ETH/UCY scene (people
#: who ignore the chair); ``empty_SCENE`` is the same trip with nobody, for the time ratio.
REPLAY_SCENARIOS = tuple(f"{kind}_{scene}" for kind in ("replay", "empty")
                         for scene in ("eth", "hotel", "univ", "zara1", "zara2"))  # fmt: skip
#: Where the replayed scenes are read (the test splits; ``../shared/data/pedestrians``
#: holds the same bytes).
REPLAY_DATA = Path(__file__).resolve().parents[2] / "tests" / "data" / "pedestrians"
#: The open room of the CrowdNav scenarios (width, height, resolution): walls beyond reach.
CROWDNAV_ROOM = (16.0, 16.0, 0.05)
PEOPLE = (5, 10, 20)
METHODS = ("rrtx", "astar_people", "rrtstar_static")
#: The crossing and circle scenarios' room: width, height (m), resolution (m per cell).
ROOM = (14.0, 10.0, 0.05)
ROBOT_X = 5.5
#: RRTX settings of the campaign (RRTXConfig fields); the defaults otherwise.
RRTX_OPTIONS: dict[str, Any] = {
    "initial_samples": 800,
    "samples_per_update": 20,
    "max_nodes": 2000,
    "time_horizon": 40.0,
}
#: Suffix of a method run with the people-aware tracker (``WheelchairParams.people_planes``).
PEOPLE_PLANES = " (people planes)"
_SCENARIO_NAMES = {"crossing": "perpendicular_crossing", "circle": "circle_crossing"}


def room(
    width: float = ROOM[0], height: float = ROOM[1], resolution: float = ROOM[2]
) -> OccupancyGrid:
    """An empty room centred at the origin, walls one cell thick on the border."""
    nx, ny = round(width / resolution), round(height / resolution)
    data = np.zeros((ny, nx), np.int8)
    data[[0, -1], :] = 100
    data[:, [0, -1]] = 100
    origin = (-width / 2, -height / 2, 0.0)
    return OccupancyGrid(data, resolution, origin, name=f"room {width:g} x {height:g} m")


def run_config(
    scenario: str,
    n_people: int,
    seed: int,
    method: str,
    time_limit: float = 60.0,
    rrtstar_iterations: int = 3000,
    *,
    room_size: tuple[float, float, float] = ROOM,
    robot_x: float = ROBOT_X,
    rrtx_options: dict[str, Any] | None = None,
    rrtx_planner: str = "rrtx",
    record_scans: bool = False,
    tracker_params: dict[str, Any] | None = None,
    people_see_robot: bool | None = None,
    replay_data: str | Path | None = None,
) -> SimConfig:
    """The :class:`SimConfig` of one run (the run is a function of it).

    The keyword arguments default to the campaign's settings; notebook 02's
    fast mode shrinks them (room, start and goal at ``-robot_x`` and
    ``robot_x``, RRTX options) and logs RRTX through its own registered name.
    ``tracker_params``: :class:`~crowdplan.tracking.WheelchairParams` fields for
    every method's MPC (None: the defaults), e.g. ``{"fallback_robot_radius": 0.1}``.
    ``people_see_robot``: None gives the campaign's setting (people see the chair in
    this campaign's scenarios, not in CrowdNav's, whose people are blind to it).
    ``replay_data``: the folder of the ETH/UCY scenes for ``replay_*`` and ``empty_*``
    (default :data:`REPLAY_DATA`); ``seed`` is then the scene's episode.

    Raises
    ------
    InvalidArgument
        An unknown scenario or method.
    """
    see = True
    if scenario == "head_on":
        where: dict[str, Any] = {"map": None, "scenario": "corridor_head_on"}
    elif scenario in CROWDNAV_SCENARIOS:
        where = {
            "map": room(*CROWDNAV_ROOM),
            "scenario": scenario.removeprefix("crowdnav_") + "_crossing",
            "start": (0.0, -4.0, math.pi / 2),
            "goal": (0.0, 4.0),
        }
        see = False
    elif scenario in REPLAY_SCENARIOS:
        where = _replay_world(scenario, seed, replay_data)
        see = False
    elif scenario in _SCENARIO_NAMES:
        where = {
            "map": room(*room_size),
            "scenario": _SCENARIO_NAMES[scenario],
            "start": (-robot_x, 0.0, 0.0),
            "goal": (robot_x, 0.0),
        }
    else:
        names = ", ".join(SCENARIOS + CROWDNAV_SCENARIOS + REPLAY_SCENARIOS)
        raise InvalidArgument(f"unknown scenario {scenario!r}; scenarios: {names}")
    if method == "rrtx":
        options = dict(RRTX_OPTIONS if rrtx_options is None else rrtx_options)
        planner, nav = rrtx_planner, NavigatorConfig()
    elif method == "astar_people":
        planner, options = "astar", {"shortcut": True}
        nav = NavigatorConfig(people_as_obstacles=True, replan_period=0.2, min_replan_interval=0.2)
    elif method == "rrtstar_static":
        planner, options = "rrtstar", {}
        nav = NavigatorConfig(replan_when_blocked=False, planner_max_iterations=rrtstar_iterations)
    else:
        raise InvalidArgument(f"unknown method {method!r}; methods: {', '.join(METHODS)}")
    return SimConfig(
        n_people=n_people,
        seed=seed,
        planner=planner,
        planner_options=options,
        navigator=nav,
        tracker="mpc" if tracker_params is None else partial(_mpc, dict(tracker_params)),
        people_see_robot=see if people_see_robot is None else people_see_robot,
        time_limit=time_limit,
        record_scans=record_scans,
        **where,
    )


def _replay_world(scenario: str, episode: int, data: str | Path | None) -> dict[str, Any]:
    """The map, crowd and trip of a ``replay_SCENE`` or ``empty_SCENE`` run."""
    from crowdplan.sim.replay import episode_world

    kind, scene = scenario.split("_", 1)
    return episode_world(REPLAY_DATA if data is None else data, scene, episode,
                         people=kind == "replay")  # fmt: skip


def _mpc(params: dict[str, Any]) -> WheelchairMPC:
    return WheelchairMPC(WheelchairParams(**params))


_KEEP = (
    "outcome",
    "success",
    "people_collisions",
    "wall_collision",
    "min_distance_to_people",
    "personal_space_time",
    "time_to_goal",
    "path_length",
    "replans",
    "n_people",
    "planning_time_median",
    "planning_time_p95",
    "invalid_updates",
    "chair_caused_collisions",
    "passive_collisions",
    "min_time_to_collision",
    "discomfort_time",
    "rms_jerk",
    "path_irregularity",
    "intrusions_intimate_by_chair",
    "intrusions_intimate_by_people",
    "intrusions_personal_by_chair",
    "intrusions_personal_by_people",
    "spl",
    "time_stalled",
)


def run_one(
    key: tuple[str, int, int, str],
    time_limit: float,
    iterations: int,
    tracker_params: dict[str, Any] | None = None,
    replay_data: str | Path | None = None,
) -> dict[str, Any]:
    """One closed-loop run; errors are recorded (outcome ``error``), not raised.

    Besides the metrics, the share of control steps the tracker braked
    (``braking_fraction``) and tracked on its fallback QP (``relaxed_fraction``).
    """
    scenario, n, seed, method = key
    tic = time.perf_counter()
    row: dict[str, Any] = {"scenario": scenario, "people": n, "seed": seed, "method": method}
    base = method.removesuffix(PEOPLE_PLANES)
    if base != method:  # the same method with the people-aware tracker
        tracker_params = {**(tracker_params or {}), "people_planes": True}
    try:
        cfg = run_config(scenario, n, seed, base, time_limit, iterations,
                         tracker_params=tracker_params, replay_data=replay_data)  # fmt: skip
        result = simulate(cfg, False)
        row.update({k: result.metrics.get(k) for k in _KEEP})
        row["final_distance"] = float(np.hypot(*(result.states[-1, :2] - result.goal[:2])))
        status = np.asarray(result.control["status"])
        row["braking_fraction"] = float(np.char.startswith(status.astype(str), "braking").mean())
        row["relaxed_fraction"] = float((status == "tracking_relaxed").mean())
        solve = np.asarray(result.control["solve_time"], dtype=np.float64)
        # Every step's solve time, us: the campaign's quantiles pool them over its runs.
        row["solve_times_us"] = np.round(solve[np.isfinite(solve)] * 1e6).astype(int).tolist()
    except Exception as exc:  # a planning error of the first plan, or a bug: keep going
        row.update(outcome="error", success=False, error=f"{type(exc).__name__}: {exc}")
    row["wall_s"] = time.perf_counter() - tic
    return row


def run_key(row: dict[str, Any]) -> tuple[str, int, int, str]:
    """A run's key ``(scenario, people, seed, method)``."""
    return (row["scenario"], int(row["people"]), int(row["seed"]), row["method"])


def _cell_of(row: dict[str, Any]) -> tuple[str, int, str]:
    """A run's cell ``(scenario, people, method)``."""
    return row["scenario"], int(row["people"]), row["method"]


def _cell_order(cell: tuple[str, int, str]) -> tuple[int, int, int, str]:
    """Cells (scenario, people, method) in the campaign's order."""
    method = cell[2].split(" ")[0]  # "astar_people (people planes)": a tracker variant
    every = SCENARIOS + CROWDNAV_SCENARIOS + REPLAY_SCENARIOS
    return every.index(cell[0]), cell[1], METHODS.index(method), cell[2]


def summarise(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One summary per (scenario, people, method): counts and medians."""
    cells: dict[tuple[str, int, str], list[dict[str, Any]]] = {}
    for r in rows:
        cells.setdefault(_cell_of(r), []).append(r)
    out = []
    for (sc, n, method), rs in sorted(cells.items(), key=lambda kv: _cell_order(kv[0])):

        def med(name: str, among: list[dict[str, Any]] = rs) -> float | None:
            vals = [r[name] for r in among if r.get(name) is not None]
            return float(np.median(vals)) if vals else None

        ok = [r for r in rs if r.get("success")]
        out.append(
            {
                "scenario": sc,
                "people": n,
                "method": method,
                "runs": len(rs),
                "success": len(ok),
                "collision_runs": sum(
                    bool(r.get("people_collisions")) or bool(r.get("wall_collision")) for r in rs
                ),
                "people_collision_runs": sum(bool(r.get("people_collisions")) for r in rs),
                "timeouts": sum(r.get("outcome") == "timeout" for r in rs),
                "errors": sum(r.get("outcome") == "error" for r in rs),
                "min_distance_median": med("min_distance_to_people"),
                "min_distance_min": min(
                    (
                        r["min_distance_to_people"]
                        for r in rs
                        if r.get("min_distance_to_people") is not None
                    ),
                    default=None,
                ),
                "personal_space_median": med("personal_space_time"),
                "chair_caused": sum(int(r.get("chair_caused_collisions") or 0) for r in rs),
                "passive": sum(int(r.get("passive_collisions") or 0) for r in rs),
                "spl_mean": float(np.mean([r.get("spl") or 0.0 for r in rs])) if rs else None,
                "ttc_min_median": med("min_time_to_collision"),
                "discomfort_median": med("discomfort_time"),
                "rms_jerk_median": med("rms_jerk"),
                "irregularity_median": med("path_irregularity"),
                "stalled_median": med("time_stalled"),
                **_pooled_solve_times(rs),
                "intrusions_by_chair": sum(
                    int(r.get("intrusions_intimate_by_chair") or 0) for r in rs
                ),
                "intrusions_by_people": sum(
                    int(r.get("intrusions_intimate_by_people") or 0) for r in rs
                ),
                "time_to_goal_median": med("time_to_goal", ok),
                "final_distance_median": med("final_distance"),
                "planning_time_median": med("planning_time_median"),
                "planning_time_p95_median": med("planning_time_p95"),
                "wall_s_median": med("wall_s"),
            }
        )
    return out


def replay_time_ratios(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per replayed scene and method: how much longer the arrivals took than the same
    episode's trip with nobody (``empty_SCENE``, same method and seed).

    ``within_1_25`` counts the episodes that arrived with people in at most 1.25 times
    their time without; ``episodes`` those with both runs, ``arrived`` those that
    arrived with people.

    Examples
    --------
    >>> rows = [dict(scenario="replay_zara1", seed=0, method="rrtx", success=True,
    ...              time_to_goal=25.0),
    ...         dict(scenario="empty_zara1", seed=0, method="rrtx", success=True,
    ...              time_to_goal=20.0)]
    >>> replay_time_ratios(rows)[0]["median_ratio"], replay_time_ratios(rows)[0]["within_1_25"]
    (1.25, 1)
    """
    empty = {
        (r["scenario"].removeprefix("empty_"), r["seed"], r["method"]): r
        for r in rows
        if r["scenario"].startswith("empty_") and r.get("success")
    }
    cells: dict[tuple[str, str], list[tuple[dict[str, Any], dict[str, Any]]]] = {}
    for r in rows:
        if not r["scenario"].startswith("replay_"):
            continue
        scene = r["scenario"].removeprefix("replay_")
        alone = empty.get((scene, r["seed"], r["method"]))
        if alone is not None:
            cells.setdefault((scene, r["method"]), []).append((r, alone))
    out = []
    for (scene, method), pairs in sorted(cells.items()):
        ratios = [r["time_to_goal"] / e["time_to_goal"] for r, e in pairs if r.get("success")]
        out.append(
            {
                "scene": scene,
                "method": method,
                "episodes": len(pairs),
                "arrived": len(ratios),
                "within_1_25": sum(x <= 1.25 + 1e-12 for x in ratios),
                "median_ratio": float(np.median(ratios)) if ratios else None,
            }
        )
    return out


def _pooled_solve_times(rows: list[dict[str, Any]]) -> dict[str, float | None]:
    """Median and 99th percentile of every tracker step's solve time of ``rows``, ms."""
    times = [t for r in rows for t in r.get("solve_times_us", ())]
    if not times:
        return {"solve_median_ms": None, "solve_p99_ms": None}
    a = np.asarray(times, dtype=np.float64) / 1e3
    return {"solve_median_ms": float(np.median(a)), "solve_p99_ms": float(np.percentile(a, 99))}


def _fmt(v: Any, spec: str = ".2f") -> str:
    return "-" if v is None else format(v, spec)


def print_table(summary: list[dict[str, Any]], file: Any = None) -> None:
    """The summary as a Markdown table (on ``file``, default stdout)."""
    head = (
        "| scenario | people | method | runs | success | collisions (people) | timeouts | "
        "min dist median / min [m] | personal space median [s] | time to goal median [s] | "
        "final distance to goal median [m] | plan call median / p95 [s] | "
        "contacts chair / passive | SPL mean | min TTC median [s] | discomfort median [s] | "
        "RMS jerk median [m/s^3] | irregularity median [rad] | stalled median [s] | "
        "intimate intrusions chair / people | MPC step median / p99 [ms] |"
    )
    rows = (
        f"| {s['scenario']} | {s['people']} | {s['method']} | {s['runs']} | {s['success']} | "
        f"{s['collision_runs']} ({s['people_collision_runs']}) | {s['timeouts']} | "
        f"{_fmt(s['min_distance_median'])} / {_fmt(s['min_distance_min'])} | "
        f"{_fmt(s['personal_space_median'], '.1f')} | "
        f"{_fmt(s['time_to_goal_median'], '.1f')} | "
        f"{_fmt(s['final_distance_median'])} | "
        f"{_fmt(s['planning_time_median'], '.3f')} / "
        f"{_fmt(s.get('planning_time_p95_median'), '.3f')} | "
        f"{s.get('chair_caused', '-')} / {s.get('passive', '-')} | "
        f"{_fmt(s.get('spl_mean'))} | {_fmt(s.get('ttc_min_median'))} | "
        f"{_fmt(s.get('discomfort_median'), '.1f')} | {_fmt(s.get('rms_jerk_median'))} | "
        f"{_fmt(s.get('irregularity_median'))} | {_fmt(s.get('stalled_median'), '.1f')} | "
        f"{s.get('intrusions_by_chair', '-')} / {s.get('intrusions_by_people', '-')} | "
        f"{_fmt(s.get('solve_median_ms'))} / {_fmt(s.get('solve_p99_ms'))} |"
        for s in summary
    )
    _print_markdown(head, rows, file)


def _print_markdown(head: str, rows: Any, file: Any) -> None:
    """A Markdown table: the header line, its rule, then the rows (on ``file``, default stdout)."""
    file = sys.stdout if file is None else file
    print(head, file=file)
    print("|" + "---|" * (head.count("|") - 1), file=file)
    for row in rows:
        print(row, file=file)


def common_rows(
    rows: list[dict[str, Any]], other: list[dict[str, Any]]
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The rows of both campaigns whose (scenario, people, seed, method) both have."""
    both = {run_key(r) for r in rows} & {run_key(r) for r in other}
    return [r for r in rows if run_key(r) in both], [r for r in other if run_key(r) in both]


def paired_changes(rows: list[dict[str, Any]], other: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Run by run, per (scenario, people, method): how ``rows`` changed ``other``'s outcomes.

    On the runs both campaigns have: successes ``gained`` (a success here, not
    there) and ``lost``; the two-sided sign test's p-value of gained against
    lost (``scipy.stats.binomtest``; 1.0 when nothing changed), which says
    whether the change could be the closed loop's chaos alone; and the median
    of the runs' time-to-goal differences (here minus there) over the runs
    both finished.

    Examples
    --------
    >>> a = [{"scenario": "circle", "people": 5, "seed": s, "method": "rrtx",
    ...       "success": s < 9, "time_to_goal": 30.0 if s < 9 else None} for s in range(10)]
    >>> b = [dict(r, success=s < 2, time_to_goal=32.0 if s < 2 else None)
    ...      for s, r in enumerate(a)]
    >>> c = paired_changes(a, b)[0]
    >>> c["gained"], c["lost"], round(c["p_value"], 3), c["time_to_goal_change_median"]
    (7, 0, 0.016, -2.0)
    """
    from scipy.stats import binomtest

    theirs = {run_key(r): r for r in other}
    cells: dict[tuple[str, int, str], list[tuple[dict[str, Any], dict[str, Any]]]] = {}
    for r in rows:
        o = theirs.get(run_key(r))
        if o is not None:
            cells.setdefault(_cell_of(r), []).append((r, o))
    out = []
    for (sc, n, method), pairs in sorted(cells.items(), key=lambda kv: _cell_order(kv[0])):
        gained = sum(bool(a.get("success")) and not b.get("success") for a, b in pairs)
        lost = sum(bool(b.get("success")) and not a.get("success") for a, b in pairs)
        dt = [a["time_to_goal"] - b["time_to_goal"] for a, b in pairs
              if a.get("success") and b.get("success")]  # fmt: skip
        out.append(
            {
                "scenario": sc,
                "people": n,
                "method": method,
                "runs": len(pairs),
                "gained": gained,
                "lost": lost,
                "p_value": float(binomtest(gained, gained + lost).pvalue) if gained + lost else 1.0,
                "time_to_goal_change_median": float(np.median(dt)) if dt else None,
            }
        )
    return out


def print_paired(changes: list[dict[str, Any]], file: Any = None) -> None:
    """:func:`paired_changes` as a Markdown table (on ``file``, default stdout)."""
    head = (
        "| scenario | people | method | runs | gained | lost | sign test p | "
        "time to goal change median [s] |"
    )
    rows = (
        f"| {c['scenario']} | {c['people']} | {c['method']} | {c['runs']} | {c['gained']} | "
        f"{c['lost']} | {c['p_value']:.2g} | {_fmt(c['time_to_goal_change_median'], '+.1f')} |"
        for c in changes
    )
    _print_markdown(head, rows, file)


def other_methods(rows: list[dict[str, Any]], other: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """``rows`` plus ``other``'s rows of the methods ``rows`` lacks (a campaign that reran
    some methods, beside the previous one's runs of the rest)."""
    ours = {r["method"] for r in rows}
    return [*rows, *(r for r in other if r["method"] not in ours)]
