"""RRT*-MP: convergence to the lattice A* optimum, iteration rate, library build time and size.

Usage::

    python benchmarks/rrtstar_mp.py                  # 10 station queries, 10 s each
    python benchmarks/rrtstar_mp.py --queries 20 --seconds 10 --json out.json
    python benchmarks/rrtstar_mp.py --no-build       # skip the library build

Method: random start/goal pairs on the bundled station map (0.05 m), both free
for a 0.35 m disc, 5 to 12 m apart, start heading 0, goal heading free. Lattice
A* on the shipped library gives the optimum; RRT*-MP runs once per query for
``--seconds`` of wall time and records its best cost at every improvement, so
its cost after 1, 5 and 10 s is read from one run. A query without a solution
by a checkpoint counts as ratio ``inf`` there (the median is still reported).
The build section rebuilds the default library with ``--workers`` processes
into a temporary file and reports its wall time and size.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from crowdplan.core import PlannerTimedOut
from crowdplan.fileio import write_json
from crowdplan.maps.bundled import load_map
from crowdplan.planners import primitives as P
from crowdplan.planners.base import Problem
from crowdplan.planners.lattice_astar import LatticeAStar
from crowdplan.planners.rrtstar_mp import RRTStarMP

RADIUS = 0.35


def queries(n: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    grid = load_map("station")
    free = np.argwhere(~grid.inflated_mask(RADIUS))
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        a, b = free[rng.integers(len(free), size=2)]
        s, e = grid.cell_to_world([[a[1], a[0]], [b[1], b[0]]])
        if 5.0 < np.hypot(*(e - s)) < 12.0:
            out.append((s, e))
    return out


def convergence(n: int, seconds: float, seed: int) -> dict:
    grid = load_map("station")
    checkpoints = [t for t in (1.0, 5.0, 10.0) if t <= seconds] or [seconds]
    rows = []
    for k, (s, e) in enumerate(queries(n, seed)):
        problem = Problem(grid, start=(*s, 0.0), goal=e, robot_radius=RADIUS, seed=k)
        t0 = time.perf_counter()
        oracle = LatticeAStar().plan(problem)
        t_astar = time.perf_counter() - t0
        timed = Problem(grid, start=(*s, 0.0), goal=e, robot_radius=RADIUS, seed=k,
                        time_limit=seconds)  # fmt: skip
        try:
            result = RRTStarMP().plan(timed)
            hist = result.stats.extra["history"]
            rrt_cost, its, tree = result.cost.total, result.stats.iterations, result.stats.tree_size
            rate = its / result.stats.time_s
        except PlannerTimedOut:  # no solution within the budget: inf at every checkpoint
            hist, rrt_cost, its, tree, rate = np.zeros((0, 3)), float("inf"), 0, 0, float("nan")
        ratios = []
        for t in checkpoints:
            i = np.searchsorted(hist[:, 0], t, side="right") - 1
            ratios.append(float(hist[i, 2] / oracle.cost.total) if i >= 0 else float("inf"))
        row = {
            "start": s.tolist(), "goal": e.tolist(), "optimum": oracle.cost.total,
            "astar_seconds": t_astar, "astar_expansions": oracle.stats.expansions,
            "rrt_cost": rrt_cost, "first_solution_s": float(hist[0, 0]) if len(hist) else None,
            "iterations": its, "tree_size": tree, "iterations_per_s": rate,
            "ratios": dict(zip([f"{t:g}s" for t in checkpoints], ratios)),
        }  # fmt: skip
        rows.append(row)
        print(
            f"query {k:2d}: optimum {oracle.cost.total:7.2f} (A* {t_astar:5.2f} s)  "
            + "  ".join(f"{key} {v:6.3f}" for key, v in row["ratios"].items())
            + f"  {row['iterations_per_s']:7.0f} it/s",
            file=sys.stderr,
        )
    med = {key: float(np.median([r["ratios"][key] for r in rows])) for key in rows[0]["ratios"]}
    return {
        "queries": rows,
        "median_ratio": med,
        "median_iterations_per_s": float(np.nanmedian([r["iterations_per_s"] for r in rows])),
        "median_astar_seconds": float(np.median([r["astar_seconds"] for r in rows])),
    }


def build(workers: int) -> dict:
    t0 = time.perf_counter()
    lib = P.build_library(P.LibraryConfig(), progress=True, workers=workers)
    seconds = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        path = lib.save(Path(tmp) / "lib.npz")
        size = path.stat().st_size
    n_ocp = len(P._orbit_representatives(P.enumerate_targets(lib.config), lib.config.lattice))
    return {
        "build_seconds": seconds, "workers": workers, "ocps": n_ocp,
        "stored": lib.n_stored, "primitives": lib.n_primitives, "file_bytes": size,
        "memory_bytes": lib.nbytes(),
    }  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--queries", type=int, default=10)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--no-build", action="store_true")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    out: dict = {}
    if not args.no_build:
        out["library"] = build(args.workers)
        print(f"library: {json.dumps(out['library'])}", file=sys.stderr)
    out["convergence"] = convergence(args.queries, args.seconds, args.seed)
    summary = {k: v for k, v in out["convergence"].items() if k != "queries"}
    print(json.dumps({"library": out.get("library"), **summary}, indent=2))
    if args.json:
        write_json(args.json, out)


if __name__ == "__main__":
    main()
