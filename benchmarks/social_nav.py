"""Social navigation in closed loop: RRTX against two baselines, in the same runs.

Issue 6, "social navigation in closed loop". Three scenarios x {5, 10, 20}
people x ``--seeds`` seeds, and in every (scenario, people, seed) run the same
crowd (same seed -> same scenario, same crowd simulator seed, same laser
noise) for three methods, all tracked by the same MPC (``WheelchairMPC``):

``rrtx``
    The RRTX replanner in (x, y, t) (:class:`crowdplan.planners.rrtx.RRTXReplanner`),
    ``update`` at 5 Hz (every control period) with the true people tracks; its
    timed path goes to the MPC with its times.
``astar_people``
    A* (with shortcutting) replanned every 0.2 s (5 Hz) on the map with every
    tracked person's disc, grown by 0.2 m, marked occupied (so the path keeps
    ``planning radius + person radius + 0.2 m`` from each centre).
``rrtstar_static``
    One OMPL RRT* plan at the start (``--rrtstar-iterations`` iterations, a cap
    rather than a time limit so runs do not depend on the machine's load), no
    replanning at all.

Scenarios (the robot drives along x; people see the robot, ORCA):

``crossing``
    :func:`crowdplan.humans.scenarios.perpendicular_crossing` in an empty
    14 x 10 m room: people cross the robot's path at right angles, back and
    forth; robot from (-5.5, 0) to (5.5, 0).
``head_on``
    :func:`crowdplan.humans.scenarios.corridor_head_on`: a 14 x 4 m corridor,
    everybody walks west against the robot, which goes from 1.5 m from the
    west end to 1.5 m from the east end (11 m).
``circle``
    :func:`crowdplan.humans.scenarios.circle_crossing` (radius 4 m) in the same
    room; robot from (-5.5, 0) to (5.5, 0), just outside the circle, so no
    person's goal is the robot's.

Per run: outcome, success, people collisions, wall collision, minimum
boundary distance to people, time in personal space (some centre within
1.2 m of the footprint), time to goal, distance from the goal at the end,
planning-call times. Per cell: successes, collisions (runs with any), median
minimum distance, median personal-space time, median time to goal
(successes), median final distance to the goal (all runs). The simulated time
limit is ``--time-limit`` s (default 60 s, about 3x the straight drive).

Runs are written to ``--json`` (atomically, after every run) and a finished
run is skipped when the file already has it, so an interrupted campaign
resumes. ``--jobs`` runs a process pool.

Usage::

    python benchmarks/social_nav.py --seeds 50 --jobs 1 --json social_nav.json
    python benchmarks/social_nav.py --seeds 2 --people 5 --scenarios circle --methods rrtx
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from crowdplan.fileio import write_json
from crowdplan.maps.grid import OccupancyGrid
from crowdplan.navigation import RRTX_CLOSED_LOOP, NavigatorConfig
from crowdplan.sim import SimConfig, simulate

SCENARIOS = ("crossing", "head_on", "circle")
PEOPLE = (5, 10, 20)
METHODS = ("rrtx", "astar_people", "rrtstar_static")
ROOM = (14.0, 10.0)
ROBOT_X = 5.5
#: RRTX settings of the campaign (RRTXConfig fields); the defaults otherwise.
RRTX_OPTIONS: dict[str, Any] = {
    "initial_samples": 800,
    "samples_per_update": 20,
    "max_nodes": 2000,
    "time_horizon": 40.0,
}


def room(
    width: float = ROOM[0], height: float = ROOM[1], resolution: float = 0.05
) -> OccupancyGrid:
    """An empty room centred at the origin, walls one cell thick on the border."""
    nx, ny = round(width / resolution), round(height / resolution)
    data = np.zeros((ny, nx), np.int8)
    data[[0, -1], :] = 100
    data[:, [0, -1]] = 100
    return OccupancyGrid(data, resolution, (-width / 2, -height / 2, 0.0), name="room 14 x 10 m")


def run_config(
    scenario: str,
    n_people: int,
    seed: int,
    method: str,
    time_limit: float = 60.0,
    rrtstar_iterations: int = 3000,
) -> SimConfig:
    """The :class:`SimConfig` of one run (the run is a function of it)."""
    if scenario == "head_on":
        where: dict[str, Any] = {"map": None, "scenario": "corridor_head_on"}
    else:
        where = {
            "map": room(),
            "scenario": "perpendicular_crossing" if scenario == "crossing" else "circle_crossing",
            "start": (-ROBOT_X, 0.0, 0.0),
            "goal": (ROBOT_X, 0.0),
        }
    if method == "rrtx":
        planner, options, nav = "rrtx", dict(RRTX_OPTIONS), NavigatorConfig()
    elif method == "astar_people":
        planner, options = "astar", {"shortcut": True}
        nav = NavigatorConfig(people_as_obstacles=True, replan_period=0.2, min_replan_interval=0.2)
    elif method == "rrtstar_static":
        planner, options = "rrtstar", {}
        nav = NavigatorConfig(replan_when_blocked=False, planner_max_iterations=rrtstar_iterations)
    else:
        raise SystemExit(f"unknown method {method!r}; methods: {', '.join(METHODS)}")
    return SimConfig(
        n_people=n_people,
        seed=seed,
        planner=planner,
        planner_options=options,
        navigator=nav,
        tracker="mpc",
        people_see_robot=True,
        time_limit=time_limit,
        record_scans=False,
        **where,
    )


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
)


def run_one(key: tuple[str, int, int, str], time_limit: float, iterations: int) -> dict[str, Any]:
    """One closed-loop run; errors are recorded (outcome ``error``), not raised."""
    scenario, n, seed, method = key
    tic = time.perf_counter()
    row: dict[str, Any] = {"scenario": scenario, "people": n, "seed": seed, "method": method}
    try:
        result = simulate(run_config(scenario, n, seed, method, time_limit, iterations), False)
        row.update({k: result.metrics.get(k) for k in _KEEP})
        row["final_distance"] = float(np.hypot(*(result.states[-1, :2] - result.goal[:2])))
    except Exception as exc:  # a planning error of the first plan, or a bug: keep going
        row.update(outcome="error", success=False, error=f"{type(exc).__name__}: {exc}")
    row["wall_s"] = time.perf_counter() - tic
    return row


def _key(row: dict[str, Any]) -> tuple[str, int, int, str]:
    return (row["scenario"], int(row["people"]), int(row["seed"]), row["method"])


def summarise(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One summary per (scenario, people, method): counts and medians."""
    cells: dict[tuple[str, int, str], list[dict[str, Any]]] = {}
    for r in rows:
        cells.setdefault((r["scenario"], int(r["people"]), r["method"]), []).append(r)
    out = []
    for (sc, n, method), rs in sorted(
        cells.items(), key=lambda kv: (SCENARIOS.index(kv[0][0]), kv[0][1], METHODS.index(kv[0][2]))
    ):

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
                "time_to_goal_median": med("time_to_goal", ok),
                "final_distance_median": med("final_distance"),
                "planning_time_median": med("planning_time_median"),
                "planning_time_p95_median": med("planning_time_p95"),
                "wall_s_median": med("wall_s"),
            }
        )
    return out


def _fmt(v: Any, spec: str = ".2f") -> str:
    return "-" if v is None else format(v, spec)


def print_table(summary: list[dict[str, Any]], file: Any = sys.stdout) -> None:
    head = (
        "| scenario | people | method | runs | success | collisions (people) | timeouts | "
        "min dist median / min [m] | personal space median [s] | time to goal median [s] | "
        "final distance to goal median [m] | plan call median / p95 [s] |"
    )
    print(head, file=file)
    print("|" + "---|" * (head.count("|") - 1), file=file)
    for s in summary:
        print(
            f"| {s['scenario']} | {s['people']} | {s['method']} | {s['runs']} | {s['success']} | "
            f"{s['collision_runs']} ({s['people_collision_runs']}) | {s['timeouts']} | "
            f"{_fmt(s['min_distance_median'])} / {_fmt(s['min_distance_min'])} | "
            f"{_fmt(s['personal_space_median'], '.1f')} | "
            f"{_fmt(s['time_to_goal_median'], '.1f')} | "
            f"{_fmt(s['final_distance_median'])} | "
            f"{_fmt(s['planning_time_median'], '.3f')} / "
            f"{_fmt(s.get('planning_time_p95_median'), '.3f')} |",
            file=file,
        )


def common_rows(
    rows: list[dict[str, Any]], other: list[dict[str, Any]]
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The rows of both campaigns whose (scenario, people, seed, method) both have."""
    both = {_key(r) for r in rows} & {_key(r) for r in other}
    return [r for r in rows if _key(r) in both], [r for r in other if _key(r) in both]


def _git_head() -> str | None:
    """The repository's HEAD commit (which code made the rows), None outside git."""
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True,
            cwd=Path(__file__).parent,
        )  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        return None
    return out.stdout.strip()


def _load(path: Path | None) -> list[dict[str, Any]]:
    if path is None or not path.exists():
        return []
    return list(json.loads(path.read_text()).get("runs", []))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=50, help="seeds per cell (0 .. N-1)")
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS), choices=SCENARIOS)
    ap.add_argument("--people", nargs="+", type=int, default=list(PEOPLE))
    ap.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    ap.add_argument("--jobs", type=int, default=1, help="worker processes (1: in this process)")
    ap.add_argument("--json", type=Path, help="runs and summary, written after every run; resumes")
    ap.add_argument("--time-limit", type=float, default=60.0, help="simulated seconds per run")
    ap.add_argument("--rrtstar-iterations", type=int, default=3000)
    ap.add_argument(
        "--order",
        choices=("seed", "cell"),
        default="seed",
        help="seed: all cells of seed 0, then seed 1, ... (a partial campaign covers every cell)",
    )
    ap.add_argument(
        "--commit",
        help="commit the code was archived from (recorded in the meta; default: git HEAD "
        "of this file's checkout, empty when run from a git archive)",
    )
    ap.add_argument(
        "--compare",
        type=Path,
        help="run nothing: print --json's table and this campaign's, both on the runs "
        "(scenario, people, seed, method) they share",
    )
    args = ap.parse_args(argv)
    rows = _load(args.json)
    if args.compare is not None:
        ours, theirs = common_rows(rows, _load(args.compare))
        for name, part in ((args.json, ours), (args.compare, theirs)):
            print(f"\n{name}: {len(part)} runs shared\n")
            print_table(summarise(part))
        return 0
    done = {_key(r) for r in rows}
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    cells = [(sc, n, m) for sc in args.scenarios for n in args.people for m in args.methods]
    if args.order == "seed":
        todo = [(sc, n, s, m) for s in seeds for sc, n, m in cells]
    else:
        todo = [(sc, n, s, m) for sc, n, m in cells for s in seeds]
    todo = [k for k in todo if k not in done]
    meta = {
        "command": " ".join(["python", "benchmarks/social_nav.py", *(argv or sys.argv[1:])]),
        "rrtx_options": RRTX_OPTIONS,
        # The factory's closed-loop rules under the options (inf written as a string).
        "rrtx_factory": {k: repr(v) for k, v in RRTX_CLOSED_LOOP.items()},
        "commit": args.commit or _git_head(),
        "time_limit": args.time_limit,
        "rrtstar_iterations": args.rrtstar_iterations,
    }

    def save() -> None:
        if args.json is not None:
            write_json(args.json, {"meta": meta, "runs": rows, "summary": summarise(rows)})

    bar = tqdm(total=len(todo), desc="social_nav", unit="run", file=sys.stderr)
    try:
        if args.jobs <= 1:
            for key in todo:
                rows.append(run_one(key, args.time_limit, args.rrtstar_iterations))
                save()
                bar.update()
        else:
            with ProcessPoolExecutor(args.jobs) as pool:
                futures = [
                    pool.submit(run_one, k, args.time_limit, args.rrtstar_iterations) for k in todo
                ]
                for fut in as_completed(futures):
                    rows.append(fut.result())
                    save()
                    bar.update()
    finally:
        bar.close()
    print_table(summarise(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
