"""RRTX replanning cost per update among 10-50 moving people (a script, not a test).

For each crowd size the replanner is driven as the simulator drives it: one
``update`` per 1 / ``replan_rate`` seconds, the robot moved along the
returned timed path, people walking on straight lines (their true future is
the prediction's mean). Reported per crowd size: median and 90th-percentile
wall time of an update (the first, which grows the initial tree, separately),
the median CPU time of the process per update (the planner is single-threaded,
so on a shared machine this is the figure that does not move with other load),
live tree size, edges recomputed and nodes repaired (popped + orphaned) per
update, and whether every path was valid.

    python benchmarks/rrtx_replanning.py                 # 10, 30, 50 people, 25 updates
    python benchmarks/rrtx_replanning.py --people 10 50 --updates 50 --json out.json
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from crowdplan.fileio import atomic_write_bytes
from crowdplan.humans import Pedestrians
from crowdplan.maps.grid import OccupancyGrid
from crowdplan.planners.rrtx import RRTXConfig, RRTXReplanner


def crowd(n: int, seed: int, t: float) -> Pedestrians:
    rng = np.random.default_rng(seed)
    p0 = rng.uniform([2.0, 0.5], [18.0, 7.5], (n, 2))
    heading = rng.uniform(0, 2 * np.pi, n)
    v = rng.uniform(0.5, 1.3, n)[:, None] * np.column_stack([np.cos(heading), np.sin(heading)])
    return Pedestrians(np.arange(n), p0 + t * v, v)


def run(n: int, updates: int, seed: int) -> dict:
    grid = OccupancyGrid(np.zeros((80, 200), np.int8), 0.1, name="hall 20 x 8 m")
    cfg = RRTXConfig(seed=seed)
    planner = RRTXReplanner(grid, goal=(19.0, 4.0), robot_radius=0.35, config=cfg)
    pose, t = np.array([1.0, 4.0, 0.0]), 0.0
    rows = []
    for _ in range(updates):
        t0, c0 = time.perf_counter(), time.process_time()
        path = planner.update(pose, crowd(n, seed, t), t)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        rows.append(
            (
                wall,
                path.stats["tree_size"],
                path.stats["edges_recomputed"],
                path.stats["nodes_repaired"],
                path.valid,
                cpu,
            )
        )
        t += 1.0 / cfg.replan_rate
        if path.valid:
            pose = np.array(
                [
                    np.interp(t, path.times, path.positions[:, 0]),
                    np.interp(t, path.times, path.positions[:, 1]),
                    0.0,
                ]
            )
    later = np.array([r[0] for r in rows[1:]])
    return {
        "people": n,
        "first_update_s": rows[0][0],
        "update_median_s": float(np.median(later)),
        "update_p90_s": float(np.percentile(later, 90)),
        "first_cpu_s": rows[0][5],
        "update_cpu_median_s": float(np.median([r[5] for r in rows[1:]])),
        "tree_size_last": rows[-1][1],
        "edges_recomputed_median": float(np.median([r[2] for r in rows[1:]])),
        "nodes_repaired_median": float(np.median([r[3] for r in rows[1:]])),
        "all_valid": all(r[4] for r in rows),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--people", type=int, nargs="+", default=[10, 30, 50])
    parser.add_argument("--updates", type=int, default=25)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    results = [run(n, args.updates, args.seed) for n in args.people]
    head = (
        f"{'people':>6} {'first s':>8} {'median s':>9} {'p90 s':>7} {'cpu 1st':>7} "
        f"{'cpu med':>7} {'tree':>6} "
        f"{'edges/upd':>9} {'repaired/upd':>12} valid"
    )
    print(head)
    for r in results:
        print(
            f"{r['people']:>6} {r['first_update_s']:>8.2f} {r['update_median_s']:>9.3f} "
            f"{r['update_p90_s']:>7.3f} {r['first_cpu_s']:>7.2f} "
            f"{r['update_cpu_median_s']:>7.3f} {r['tree_size_last']:>6} "
            f"{r['edges_recomputed_median']:>9.0f} {r['nodes_repaired_median']:>12.0f} "
            f"{r['all_valid']}"
        )
    if args.json:
        atomic_write_bytes(args.json, json.dumps(results, indent=2).encode())


if __name__ == "__main__":
    main()
