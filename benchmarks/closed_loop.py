"""Closed-loop tables: A* + tracker on real ROS maps, and unmapped boxes in the world.

Reproduces the two tables of the closed-loop simulator (scripts, not tests):

* **Tracking on real maps**: for each map, ``--pairs`` random start/goal pairs
  (connected for the planning radius, 4-15 m apart, random start heading, no
  people), planned by A* with shortcutting and tracked in closed loop. Per map:
  success rate, collisions, and the largest P speed and per-axis P velocity
  change over every control step of every run (limits 0.55 m/s and
  ``a_max tau = 0.04 m/s``, each within 1e-3).
* **Unmapped obstacles**: on the station, ``--runs`` random pairs; one to three
  boxes (0.4-0.8 m) are put near the planned path in the *world* only, so the
  planner does not know them and only the lasers do. Success, collisions with
  the boxes and with walls, replans.

Usage::

    python benchmarks/closed_loop.py                 # both tables
    python benchmarks/closed_loop.py --table maps --pairs 20
    python benchmarks/closed_loop.py --table boxes --runs 50 --json out.json
    python benchmarks/closed_loop.py --tracker pure_pursuit
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from crowdplan.fileio import write_json
from crowdplan.maps.bundled import load_map
from crowdplan.maps.ros import load_ros_map
from crowdplan.planners import Problem, make_planner
from crowdplan.robots import RobotGeometry
from crowdplan.sim import SimConfig, simulate
from crowdplan.sim.world import boxes_on_path, random_start_goal

ROOT = Path(__file__).resolve().parent.parent
MAPS = ("building_31", "willow-2010-02-18-0.10", "avz5floor_open")
TOL = 1e-3


def _config(grid: Any, start: Any, goal: Any, tracker: str, radius: float, **kw: Any) -> SimConfig:
    return SimConfig(
        map=grid,
        scenario=None,
        start=tuple(start),
        goal=tuple(goal),
        tracker=tracker,
        geometry=RobotGeometry(planning_radius=radius),
        record_scans=False,
        **kw,
    )


def run_real_maps(
    pairs: int,
    tracker: str,
    radius: float,
    seed: int,
    maps: tuple[str, ...] = MAPS,
    only: set[int] | None = None,
) -> dict[str, Any]:
    """The tracking-on-real-maps table: one row per map (``only``: those pair indices)."""
    rows = []
    for name in maps:
        grid = load_ros_map(ROOT / "tests" / "data" / "rosmaps" / f"{name}.yaml")
        rng = np.random.default_rng(seed)
        runs = []
        for i in range(pairs):
            # Draw every pair, so pair i is the same with or without ``only``.
            start, goal = random_start_goal(grid, radius, rng, 4.0, 15.0)
            if only is not None and i not in only:
                continue
            t0 = time.perf_counter()
            m = simulate(_config(grid, start, goal, tracker, radius), progress=False).metrics
            runs.append(m)
            print(
                f"{name:24s} {i:3d} {m['outcome']:9s} t={m['duration']:5.1f}s "
                f"|u|max={m['peak_p_speed']:.4f} du={m['peak_p_delta']:.4f} "
                f"({time.perf_counter() - t0:.1f} s)",
                file=sys.stderr,
            )
        rows.append(_map_row(name, runs))
    return {"pairs_per_map": pairs, "tracker": tracker, "planning_radius": radius, "rows": rows}


def _map_row(name: str, runs: list[dict[str, Any]]) -> dict[str, Any]:
    n = len(runs)
    ok = sum(m["success"] for m in runs)
    return {
        "map": name,
        "runs": n,
        "success": ok,
        "success_rate": ok / n,
        "collisions": sum(m["wall_collision"] or m["people_collisions"] > 0 for m in runs),
        "timeouts": sum(m["outcome"] == "timeout" for m in runs),
        "max_p_speed": max(m["peak_p_speed"] for m in runs),
        "max_p_delta": max(m["peak_p_delta"] for m in runs),
        "speed_violations": sum(m["speed_violations"] for m in runs),
        "acceleration_violations": sum(m["acceleration_violations"] for m in runs),
        "mean_time_to_goal": _mean([m["time_to_goal"] for m in runs if m["success"]]),
        "solve_time_p95_max": max((m["solve_time_p95"] or 0.0) for m in runs),
    }


def _mean(values: list[float]) -> float | None:
    return float(np.mean(values)) if values else None


def run_unmapped(
    runs: int, tracker: str, radius: float, seed: int, only: set[int] | None = None
) -> dict[str, Any]:
    """The unmapped-obstacles table: boxes on the path that only the lasers see."""
    grid = load_map("station")
    planner = make_planner("astar", shortcut=True)
    rng = np.random.default_rng(seed)
    results = []
    for i in range(runs):
        start, goal = random_start_goal(grid, radius, rng, 6.0, 15.0)
        path = planner.plan(Problem(grid, start, goal, robot_radius=radius)).positions
        boxes = _clear_boxes(boxes_on_path(path, int(rng.integers(1, 4)), rng), start, goal)
        if only is not None and i not in only:
            continue  # drawn anyway, so run i is the same with or without ``only``
        cfg = _config(grid, start, goal, tracker, radius, boxes=tuple(boxes))
        t0 = time.perf_counter()
        r = simulate(cfg, progress=False)
        m = r.metrics
        box_hit = _box_collision(r, boxes)
        results.append({**m, "box_collision": box_hit, "n_boxes": len(boxes)})
        print(
            f"boxes {i:3d} {m['outcome']:9s} boxes={len(boxes)} box_hit={box_hit} "
            f"wall={m['wall_collision']} replans={m['replans']} "
            f"({time.perf_counter() - t0:.1f} s)",
            file=sys.stderr,
        )
    n = len(results)
    return {
        "runs": n,
        "tracker": tracker,
        "success": sum(m["success"] for m in results),
        "collisions_any": sum(m["wall_collision"] for m in results),
        "collisions_with_boxes": sum(m["box_collision"] for m in results),
        "timeouts": sum(m["outcome"] == "timeout" for m in results),
        "mean_replans": float(np.mean([m["replans"] for m in results])),
        "min_wall_clearance": min(m["min_wall_clearance"] for m in results),
    }


def _clear_boxes(boxes: list, start: Any, goal: Any, keep: float = 1.2) -> list:
    """Boxes farther than ``keep`` from the start and goal (the chair must fit there)."""
    out = []
    for b in boxes:
        near = [
            np.hypot(max(b[0] - p[0], 0, p[0] - b[2]), max(b[1] - p[1], 0, p[1] - b[3])) < keep
            for p in (start, goal)
        ]
        if not any(near):
            out.append(b)
    return out


def _box_collision(result: Any, boxes: list) -> bool:
    """Whether the footprint disc ever overlapped a cell the world has and the map lacks."""
    grid = result.world
    extra = grid.obstacle_mask() & ~result.planner_map.obstacle_mask()
    iy, ix = np.nonzero(extra)
    if ix.size == 0:
        return False
    uv = grid.world_to_grid(result.states[:, :2])  # exact disc-square distance, in cells
    dx = np.maximum(np.maximum(ix[None, :] - uv[:, :1], uv[:, :1] - (ix[None, :] + 1)), 0)
    dy = np.maximum(np.maximum(iy[None, :] - uv[:, 1:], uv[:, 1:] - (iy[None, :] + 1)), 0)
    d = np.hypot(dx, dy).min(axis=1) * grid.resolution
    return bool((d <= result.config.geometry.body_radius).any())


def _print_maps(table: dict[str, Any]) -> None:
    print(f"\nTracking on real maps ({table['pairs_per_map']} pairs each, {table['tracker']})")
    print("| map | runs | success | collisions | timeouts | max |u| | max du | v/a viol |")
    print("|---|---|---|---|---|---|---|---|")
    for r in table["rows"]:
        print(
            f"| {r['map']} | {r['runs']} | {r['success']} ({100 * r['success_rate']:.0f} %) | "
            f"{r['collisions']} | {r['timeouts']} | {r['max_p_speed']:.4f} | "
            f"{r['max_p_delta']:.4f} | {r['speed_violations']}/{r['acceleration_violations']} |"
        )


def _print_boxes(table: dict[str, Any]) -> None:
    print(f"\nUnmapped obstacles ({table['runs']} runs, {table['tracker']})")
    for k, v in table.items():
        print(f"  {k}: {v}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--table", choices=("maps", "boxes", "both"), default="both")
    ap.add_argument("--pairs", type=int, default=20, help="start/goal pairs per real map")
    ap.add_argument("--runs", type=int, default=50, help="runs with unmapped boxes")
    ap.add_argument("--tracker", default="mpc", choices=("mpc", "pure_pursuit"))
    ap.add_argument("--radius", type=float, default=0.6, help="planning radius, m")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path, help="write the tables here (atomically)")
    ap.add_argument("--map", dest="maps", action="append", choices=MAPS,
                    help="only this real map (repeatable)")  # fmt: skip
    ap.add_argument("--only", type=int, action="append",
                    help="only this pair / run index (repeatable; same draws)")  # fmt: skip
    args = ap.parse_args(argv)
    only = set(args.only) if args.only else None
    out: dict[str, Any] = {}
    if args.table in ("maps", "both"):
        maps = tuple(args.maps) if args.maps else MAPS
        out["real_maps"] = run_real_maps(
            args.pairs, args.tracker, args.radius, args.seed, maps, only
        )
        _print_maps(out["real_maps"])
    if args.table in ("boxes", "both"):
        out["unmapped"] = run_unmapped(args.runs, args.tracker, args.radius, args.seed, only)
        _print_boxes(out["unmapped"])
    if args.json:
        write_json(args.json, out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
