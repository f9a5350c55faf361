"""RRT*-MP: convergence to the lattice A* optimum, iteration rate, library build time and size.

Usage::

    python benchmarks/rrtstar_mp.py                  # 10 station queries, 10 s each
    python benchmarks/rrtstar_mp.py --queries 20 --seconds 10 --json out.json
    python benchmarks/rrtstar_mp.py --no-build       # skip the library build
    python benchmarks/rrtstar_mp.py --no-build --variant frontier:frontier_bias=0.5 \
        --variant path:path_bias=0.3                 # sampling variants, same queries

Method: random start/goal pairs on the bundled station map (0.05 m), both free
for a 0.35 m disc, 5 to 12 m apart, start heading 0, goal heading free. Lattice
A* on the shipped library gives the optimum; RRT*-MP runs once per query for
``--seconds`` of wall time and records its best cost at every improvement, so
its cost after 1, 5 and 10 s is read from one run. A query without a solution
by a checkpoint counts as ratio ``inf`` there (the median is still reported).
``--variant`` adds configurations of RRT*-MP run on the same queries and seeds
(interleaved with the default); medians are reported over all queries and
over the detour queries (optimum arc length >= 1.2 x the straight distance).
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

from crowdplan.core import GoalOccupied, PlannerTimedOut, StartOccupied
from crowdplan.fileio import write_json
from crowdplan.maps.bundled import load_map
from crowdplan.planners import primitives as P
from crowdplan.planners.base import Problem
from crowdplan.planners.lattice_astar import LatticeAStar
from crowdplan.planners.rrtstar_mp import RRTStarMP, RRTStarMPConfig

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


def parse_variant(text: str) -> tuple[str, dict]:
    """``name:key=value,key=value`` -> (name, RRTStarMPConfig fields)."""
    name, _, spec = text.partition(":")
    fields: dict = {}
    for item in filter(None, spec.split(",")):
        key, _, value = item.partition("=")
        fields[key] = json.loads(value)
    RRTStarMPConfig(**fields)  # fail early on a bad field
    return name, fields


def _ratios(hist: np.ndarray, optimum: float, checkpoints: list[float]) -> list[float]:
    out = []
    for t in checkpoints:
        i = np.searchsorted(hist[:, 0], t, side="right") - 1
        out.append(float(hist[i, 2] / optimum) if i >= 0 else float("inf"))
    return out


def convergence(
    n: int, seconds: float, seed: int, variants: list[tuple[str, dict]], detours_only: bool = False
) -> dict:
    """Every variant on every query (same seed), interleaved, against the lattice A* optimum.

    A query is a *detour* when the optimum's arc length is at least 1.2 times
    the straight distance from start to goal; ``detours_only`` keeps only those
    (drawing more random pairs until ``n`` are found).
    """
    grid = load_map("station")
    checkpoints = [t for t in (1.0, 5.0, 10.0) if t <= seconds] or [seconds]
    rows = []
    for k, (s, e) in enumerate(queries(20 * n if detours_only else n, seed)):
        if len(rows) == n:
            break
        problem = Problem(grid, start=(*s, 0.0), goal=e, robot_radius=RADIUS, seed=k)
        t0 = time.perf_counter()
        try:
            oracle = LatticeAStar().plan(problem)
        except (StartOccupied, GoalOccupied):
            # The disc is free at the drawn point but its lattice point is not: no query.
            continue
        t_astar = time.perf_counter() - t0
        detour = oracle.cost.length / float(np.hypot(*(e - s)))
        if detours_only and detour < 1.2:
            continue
        timed = Problem(grid, start=(*s, 0.0), goal=e, robot_radius=RADIUS, seed=k,
                        time_limit=seconds)  # fmt: skip
        row = {
            "start": s.tolist(), "goal": e.tolist(), "optimum": oracle.cost.total,
            "astar_seconds": t_astar, "astar_expansions": oracle.stats.expansions,
            "detour_factor": detour, "detour": detour >= 1.2, "variants": {},
        }  # fmt: skip
        for name, fields in variants:
            try:
                result = RRTStarMP(RRTStarMPConfig(**fields)).plan(timed)
                hist = result.stats.extra["history"]
                its, tree = result.stats.iterations, result.stats.tree_size
                rate = its / result.stats.time_s
            except PlannerTimedOut:  # no solution within the budget: inf at every checkpoint
                hist, its, tree, rate = np.zeros((0, 3)), 0, 0, float("nan")
            row["variants"][name] = {
                "first_solution_s": float(hist[0, 0]) if len(hist) else None,
                "iterations": its, "tree_size": tree, "iterations_per_s": rate,
                "ratios": dict(zip([f"{t:g}s" for t in checkpoints],
                                   _ratios(hist, oracle.cost.total, checkpoints))),
            }  # fmt: skip
        rows.append(row)
        print(
            f"query {k:2d}: optimum {oracle.cost.total:7.2f} detour {detour:4.2f}  "
            + "  ".join(
                f"{name} " + " ".join(f"{v:6.3f}" for v in row["variants"][name]["ratios"].values())
                for name, _ in variants
            ),
            file=sys.stderr,
            flush=True,
        )
    summary: dict = {}
    for name, fields in variants:
        entry: dict = {"config": fields}
        for label, sel in (("all", rows), ("detour", [r for r in rows if r["detour"]])):
            if not sel:
                continue
            entry[f"median_ratio_{label}"] = {
                f"{t:g}s": float(np.median([r["variants"][name]["ratios"][f"{t:g}s"] for r in sel]))
                for t in checkpoints
            }
            entry[f"queries_{label}"] = len(sel)
        entry["median_iterations_per_s"] = float(
            np.nanmedian([r["variants"][name]["iterations_per_s"] for r in rows])
        )
        summary[name] = entry
    return {
        "queries": rows,
        "variants": summary,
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
    ap.add_argument("--detours-only", action="store_true", help="only detour queries (>= 1.2)")
    ap.add_argument(
        "--variant",
        action="append",
        default=[],
        metavar="NAME:KEY=VALUE,...",
        help="an RRTStarMPConfig to compare with the default (repeatable), e.g. "
        "frontier:frontier_bias=0.5",
    )
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    out: dict = {}
    if not args.no_build:
        out["library"] = build(args.workers)
        print(f"library: {json.dumps(out['library'])}", file=sys.stderr)
    variants = [("default", {})] + [parse_variant(v) for v in args.variant]
    out["convergence"] = convergence(
        args.queries, args.seconds, args.seed, variants, args.detours_only
    )
    summary = {k: v for k, v in out["convergence"].items() if k != "queries"}
    print(json.dumps({"library": out.get("library"), **summary}, indent=2))
    if args.json:
        write_json(args.json, out)


if __name__ == "__main__":
    main()
