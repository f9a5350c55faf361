"""OMPL sampling planners through crowdplan: throughput side by side, and a quality campaign.

Usage::

    python benchmarks/sampling_planners.py            # full (long)
    python benchmarks/sampling_planners.py --quick    # minutes
    python benchmarks/sampling_planners.py --json out.json

**Speed.** OMPL RRT* on ``forest_512`` (150 random discs on 512 x 512 cells
at 0.05 m, start and goal in opposite corners; the map of
``reference/peers-measured.md`` section 2 is similar) for 1 s, interleaved
rounds: the built-in ``PathLengthOptimizationObjective`` against the crowd
objective (a band of crowd cost), both through :mod:`crowdplan.planners.rrtstar`
(same Python validity lookup, same motion-checking resolution), in both
neighbour modes (radius, the default, and k-nearest, OMPL's default).
Reported: vertices per second and the ratio crowd / length per round.

**Quality.** Three ROS maps of ``tests/data/rosmaps`` and three MovingAI maps
of ``tests/data/movingai``, ``--queries`` queries each (MovingAI: evenly spaced
lines of the ``.scen`` file; ROS: seeded random pairs of free cells in the
start's free region). For every planner: success rate, every path checked by
``tests/oracles.py::path_is_collision_free``, the length ratio to A* with
line-of-sight shortcutting, and the best cost at 0.1 / 0.5 / 1 / 5 s (from
``stats.extra["cost_over_time"]``, as a ratio to the A*+shortcut length).
Then, with a crowd field (Gaussian blobs on the map's free space), RRT* with
the crowd objective against RRT* with the length objective: crowd cost
avoided and length paid. Prints markdown tables.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from crowdplan.core import PlanningError  # noqa: E402
from crowdplan.maps.grid import OccupancyGrid  # noqa: E402
from crowdplan.maps.movingai import load_movingai_map, load_movingai_scenarios  # noqa: E402
from crowdplan.maps.ros import load_ros_map  # noqa: E402
from crowdplan.planners import rrtstar  # noqa: E402, F401 - registers the planners
from crowdplan.planners.astar import AStar, AStarConfig  # noqa: E402
from crowdplan.planners.base import Problem, make_planner  # noqa: E402
from crowdplan.planners.rrtstar import path_cost  # noqa: E402
from tests.oracles import path_is_collision_free  # noqa: E402

PLANNERS = ["rrtstar", "informed-rrtstar", "bitstar", "prmstar", "fmt"]
ROS_MAPS = [("depot.yaml", 0.3), ("building_31.yaml", 0.3), ("willow-2010-02-18-0.10.yaml", 0.3)]
MOVINGAI_MAPS = ["den312d.map", "arena.map", "Berlin_1_256.map"]
TIMES = (0.1, 0.5, 1.0, 5.0)


# ------------------------------------------------------------------ speed
def forest_512() -> tuple[OccupancyGrid, np.ndarray]:
    rng = np.random.default_rng(0)
    yy, xx = np.mgrid[0:512, 0:512]
    blocked = np.zeros((512, 512), bool)
    for _ in range(150):
        cx, cy, r = rng.uniform(0, 512), rng.uniform(0, 512), rng.uniform(5, 20)
        blocked |= (xx - cx) ** 2 + (yy - cy) ** 2 < r * r
    blocked[:20, :20] = blocked[-20:, -20:] = False
    grid = OccupancyGrid(np.where(blocked, 100, 0).astype(np.int8), 0.05, name="forest_512")
    cost = np.zeros(grid.shape)
    cost[200:300, :] = 2.0  # 2 per metre over a 5 m band
    return grid, cost


def speed(rounds: int, seconds: float) -> list[dict]:
    grid, cost = forest_512()
    rows = []
    for k_nearest in (False, True):
        for r in range(rounds):
            row = {"k_nearest": k_nearest, "round": r}
            for label, field in (("length", None), ("crowd", cost)):
                problem = Problem(grid, (0.3, 0.3), (25.3, 25.3), cost=field, time_limit=seconds,
                                  seed=r + 1)  # fmt: skip
                try:
                    res = make_planner("rrtstar", k_nearest=k_nearest).plan(problem)
                    stats, row[label + "_cost"] = res.stats, res.cost.total
                except PlanningError as e:  # unsolved: the exception carries the stats
                    stats, row[label + "_cost"] = e.stats, math.inf
                row[label] = stats.tree_size / stats.time_s
            row["ratio"] = row["crowd"] / row["length"]
            rows.append(row)
    return rows


def speed_table(rows: list[dict]) -> str:
    out = ["| neighbours | length objective vertices/s | crowd objective vertices/s | "
           "ratio crowd/length (median [min, max]) |", "|---|---:|---:|---:|"]  # fmt: skip
    for kn in (False, True):
        sel = [r for r in rows if r["k_nearest"] == kn]
        ratio = [r["ratio"] for r in sel]
        out.append(
            f"| {'k-nearest' if kn else 'radius (default)'} | "
            f"{np.median([r['length'] for r in sel]):.0f} | "
            f"{np.median([r['crowd'] for r in sel]):.0f} | "
            f"{np.median(ratio):.2f} [{min(ratio):.2f}, {max(ratio):.2f}] |"
        )
    return "\n".join(out)


# ---------------------------------------------------------------- quality
def queries(n: int) -> list[tuple[str, OccupancyGrid, float, list]]:
    data = ROOT / "tests" / "data"
    out = []
    rng = np.random.default_rng(0)
    for name, radius in ROS_MAPS:
        grid = load_ros_map(data / "rosmaps" / name)
        free = np.argwhere(~grid.inflated_mask(radius))
        pairs = [grid.cell_to_world(free[rng.choice(len(free), 2)][:, ::-1]) for _ in range(4 * n)]
        out.append((name, grid, radius, pairs))
    for name in MOVINGAI_MAPS:
        grid = load_movingai_map(data / "movingai" / name)
        scen = load_movingai_scenarios(data / "movingai" / f"{name}.scen")
        idx = np.linspace(len(scen) // 4, len(scen) - 1, 4 * n).astype(int)
        out.append((name, grid, 0.0, [np.array([scen[i].start_xy, scen[i].goal_xy]) for i in idx]))
    return out


def reference(grid, radius, pair, cost=None):
    problem = Problem(grid, pair[0], pair[1], radius, cost=cost)
    try:
        return AStar(AStarConfig(shortcut=True)).plan(problem)
    except PlanningError:
        return None


def cost_at(history: list, t: float) -> float:
    best = math.inf
    for when, c in history:
        if when <= t:
            best = c
    return best


def quality(n: int, time_limit: float) -> list[dict]:
    rows = []
    for name, grid, radius, pairs in queries(n):
        kept = [(p, ref) for p in pairs if (ref := reference(grid, radius, p)) is not None][:n]
        for planner in PLANNERS:
            for i, (pair, ref) in enumerate(kept):
                problem = Problem(grid, pair[0], pair[1], radius, time_limit=time_limit, seed=i + 1)
                row = {"map": name, "planner": planner, "query": i, "ref": ref.length}
                try:
                    res = make_planner(planner).plan(problem)
                except PlanningError as e:
                    row.update(ok=False, error=type(e).__name__)
                    rows.append(row)
                    continue
                hist = res.stats.extra["cost_over_time"]
                row.update(
                    ok=True,
                    free=path_is_collision_free(grid, res.positions, radius),
                    ratio=res.length / ref.length,
                    repaired=res.stats.extra["repaired_segments"],
                    **{f"t{t:g}": cost_at(hist, t) / ref.length for t in TIMES},
                )
                rows.append(row)
    return rows


def _median(xs: list[float]) -> str:
    return f"{np.median(xs):.3f}" if xs else "-"


def quality_table(rows: list[dict]) -> str:
    head = "| map | planner | solved | collision-free | length / A*+LOS (median) | "
    head += " | ".join(f"cost@{t:g}s / ref" for t in TIMES) + " | repaired paths |"
    out = [head, "|---|---|---:|---:|---:|" + "---:|" * len(TIMES) + "---:|"]
    keys = sorted(
        {(r["map"], r["planner"]) for r in rows}, key=lambda k: (k[0], PLANNERS.index(k[1]))
    )
    for m, p in keys:
        sel = [r for r in rows if r["map"] == m and r["planner"] == p]
        ok = [r for r in sel if r["ok"]]
        cells = [_median([r[f"t{t:g}"] for r in ok if math.isfinite(r[f"t{t:g}"])]) for t in TIMES]
        solved_at = [sum(math.isfinite(r[f"t{t:g}"]) for r in ok) for t in TIMES]
        cells = [f"{c} ({s})" for c, s in zip(cells, solved_at)]
        out.append(
            f"| {m} | {p} | {len(ok)}/{len(sel)} | {sum(r['free'] for r in ok)}/{len(ok)} | "
            f"{_median([r['ratio'] for r in ok])} | "
            + " | ".join(cells)
            + f" | {sum(r['repaired'] > 0 for r in ok)} |"
        )
    return "\n".join(out)


def crowd_field(grid: OccupancyGrid, rng: np.random.Generator) -> np.ndarray:
    """Gaussian crowd blobs (occupancy probability <= 0.8) at free cells, per metre for A*."""
    free = np.argwhere(grid.data == 0)
    yy, xx = np.indices(grid.shape)
    p = np.zeros(grid.shape)
    for iy, ix in free[rng.choice(len(free), 6)]:
        s = 0.08 * max(grid.shape)
        p = np.maximum(p, 0.8 * np.exp(-((xx - ix) ** 2 + (yy - iy) ** 2) / (2 * s * s)))
    return 3.0 * p / grid.resolution  # weight 3, length-weighted per metre


def crowd(n: int, time_limit: float) -> list[dict]:
    rows = []
    rng = np.random.default_rng(1)
    for name, grid, radius, pairs in queries(n):
        field = crowd_field(grid, rng)
        kept = [p for p in pairs if reference(grid, radius, p) is not None][:n]
        for i, pair in enumerate(kept):
            row = {"map": name, "query": i}
            for label, c in (("length", None), ("crowd", field)):
                problem = Problem(grid, pair[0], pair[1], radius, cost=c, time_limit=time_limit,
                                  seed=i + 1)  # fmt: skip
                try:
                    res = make_planner("rrtstar").plan(problem)
                except PlanningError:
                    row[label] = None
                    continue
                scored = Problem(grid, pair[0], pair[1], radius, cost=field)
                row[label] = path_cost(scored, res.positions)
            rows.append(row)
    return rows


def crowd_table(rows: list[dict]) -> str:
    out = ["| map | queries | crowd cost, length objective | crowd cost, crowd objective | "
           "crowd avoided | length paid |", "|---|---:|---:|---:|---:|---:|"]  # fmt: skip
    for m in dict.fromkeys(r["map"] for r in rows):
        sel = [r for r in rows if r["map"] == m and r.get("length") and r.get("crowd")]
        if not sel:
            continue
        cl = sum(r["length"][1] for r in sel)
        cc = sum(r["crowd"][1] for r in sel)
        ll = sum(r["length"][0] for r in sel)
        lc = sum(r["crowd"][0] for r in sel)
        avoided = f"{100 * (1 - cc / cl):.0f} %" if cl > 0 else "-"
        out.append(f"| {m} | {len(sel)} | {cl:.1f} | {cc:.1f} | {avoided} | "
                   f"{100 * (lc / ll - 1):+.1f} % |")  # fmt: skip
    return "\n".join(out)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="few rounds and queries, 1 s budgets")
    parser.add_argument("--queries", type=int, default=None, help="queries per map (default 20)")
    parser.add_argument("--json", type=Path, default=None, help="write all rows to this file")
    args = parser.parse_args(argv)
    n = args.queries or (3 if args.quick else 20)
    budget = 1.0 if args.quick else 5.0
    results = {}
    results["speed"] = speed(rounds=2 if args.quick else 5, seconds=1.0)
    print("## RRT* throughput, crowd objective vs length objective (1 s, forest_512)\n")
    print(speed_table(results["speed"]) + "\n", flush=True)
    results["quality"] = quality(n, budget)
    print(f"## Quality ({n} queries per map, {budget:g} s budget)\n")
    print(quality_table(results["quality"]) + "\n", flush=True)
    results["crowd"] = crowd(n, budget)
    print(f"## Crowd cost on vs off (RRT*, {budget:g} s)\n")
    print(crowd_table(results["crowd"]) + "\n")
    if args.json:
        tmp = args.json.with_suffix(args.json.suffix + ".tmp")
        tmp.write_text(json.dumps(results, indent=1, default=str))
        tmp.replace(args.json)


if __name__ == "__main__":
    main()
