"""crowdplan's grid A* against peer shortest-path tools, side by side in one run.

Every method solves the same start/goal query on the same map in each round;
methods run interleaved, in an order rotated every round, and each ratio
compares two runs of the same round (the table shows the median of those
per-round ratios), so machine noise hits all methods alike.

Methods (``cut`` = a diagonal step only needs its target cell free; ``nocut``
= both side cells too, the MovingAI rule that crowdplan uses):

* ``crowdplan astar_grid``: the compiled search on the blocked mask (nocut).
* ``crowdplan astar_grid, new mask``: the same, with a mask the kernel has not
  seen, so the per-map set-up (a pass over the grid) is included.
* ``crowdplan AStar.plan``: the planner API (endpoint checks, result object).
* ``pyastar2d``: C++ A*; unit cost for every step, Chebyshev heuristic, cut.
  It solves an easier problem; its paths are re-scored in octile length.
* ``skimage MCP_Geometric``: Dijkstra with octile costs, cut.
* ``scipy dijkstra``: full single-source Dijkstra on the nocut graph (no
  early exit); the graph build is timed once and reported separately.
* ``networkx astar_path``: on the nocut graph with the octile heuristic
  (512 maps only); build timed once.

Run ``python benchmarks/astar_vs_peers.py --help`` for the options, and see
``benchmarks/README.md`` for what each column means.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

REPO = Path(__file__).resolve().parent.parent
SQRT2 = math.sqrt(2.0)
PYASTAR = "pyastar2d"


# --------------------------------------------------------------------- maps
def random_map(n: int, seed: int = 0) -> np.ndarray:
    """25 % i.i.d. blocked cells plus 12 large rectangles (36-41 % blocked with these seeds)."""
    rng = np.random.default_rng(seed)
    blocked = rng.integers(0, 4, size=(n, n), dtype=np.uint8) == 0
    for _ in range(12):
        w, h = rng.integers(n // 16, n // 5, size=2)
        x, y = rng.integers(0, n - w), rng.integers(0, n - h)
        blocked[y : y + h, x : x + w] = True
    return blocked


def maze_map(n: int, seed: int = 0, corridor: int = 6, wall: int = 2) -> np.ndarray:
    """A perfect depth-first maze with ``corridor``-cell corridors and ``wall``-cell walls."""
    rng = np.random.default_rng(seed)
    pitch = corridor + wall
    m = n // pitch
    blocked = np.ones((n, n), bool)
    seen = np.zeros((m, m), bool)

    def carve(r0: int, c0: int, r1: int, c1: int) -> None:
        blocked[wall + r0 * pitch : wall + r1 * pitch + corridor,
                wall + c0 * pitch : wall + c1 * pitch + corridor] = False  # fmt: skip

    stack = [(0, 0)]
    seen[0, 0] = True
    carve(0, 0, 0, 0)
    while stack:
        i, j = stack[-1]
        nbrs = [
            (i + di, j + dj)
            for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1))
            if 0 <= i + di < m and 0 <= j + dj < m and not seen[i + di, j + dj]
        ]
        if not nbrs:
            stack.pop()
            continue
        ni, nj = nbrs[rng.integers(len(nbrs))]
        seen[ni, nj] = True
        carve(min(i, ni), min(j, nj), max(i, ni), max(j, nj))  # the cell and the wall between
        stack.append((ni, nj))
    return blocked


def movingai_map(directory: Path, name: str, scale: int) -> tuple[np.ndarray, tuple, tuple]:
    """A MovingAI map (row 0 at the bottom), upscaled ``scale`` times, with its longest scenario."""
    from crowdplan.maps.movingai import load_movingai_map, load_movingai_scenarios

    path = directory / name
    grid = load_movingai_map(path)
    scen = max(load_movingai_scenarios(path.with_name(path.name + ".scen")),
               key=lambda s: s.optimal_length)  # fmt: skip
    blocked = np.array(grid.obstacle_mask())
    cells = grid.world_to_cell([scen.start_xy, scen.goal_xy])
    if scale > 1:
        blocked = np.kron(blocked, np.ones((scale, scale), bool))
        cells = cells * scale
    return blocked, tuple(int(v) for v in cells[0]), tuple(int(v) for v in cells[1])


@dataclass
class Case:
    name: str
    blocked: np.ndarray
    start: tuple[int, int]  # (ix, iy)
    goal: tuple[int, int]


def corner_case(name: str, blocked: np.ndarray, margin: int) -> Case:
    n = blocked.shape[0]
    start, goal = (margin, margin), (n - 1 - margin, n - 1 - margin)
    blocked[start[1], start[0]] = blocked[goal[1], goal[0]] = False
    labels, _ = ndimage.label(~blocked)  # 4-connected = nocut-connected
    if labels[start[1], start[0]] != labels[goal[1], goal[0]]:
        raise SystemExit(f"{name}: start and goal are not connected (change the seed)")
    return Case(name, blocked, start, goal)


def build_cases(sizes: list[int], movingai_dir: Path, movingai_name: str) -> list[Case]:
    cases = []
    for n in sizes:
        cases.append(corner_case(f"random_{n}", random_map(n), 4))
        cases.append(corner_case(f"maze_{n}", maze_map(n), 5))
        scale = max(1, n // 512)
        label = f"{Path(movingai_name).stem}" + (f" x{scale}" if scale > 1 else "")
        blocked, s, g = movingai_map(movingai_dir, movingai_name, scale)
        cases.append(Case(label, blocked, s, g))
    for c in cases:
        c.blocked.setflags(write=False)
    return cases


# ---------------------------------------------------------------- the graph
def nocut_graph(blocked: np.ndarray) -> csr_matrix:
    """The 8-connected no-corner-cutting graph with octile step costs, as CSR."""
    h, w = blocked.shape
    free = ~blocked
    idx = np.arange(h * w, dtype=np.int64).reshape(h, w)
    rows, cols, vals = [], [], []
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            if dx == 0 and dy == 0:
                continue
            xs, ys = slice(max(0, -dx), w - max(0, dx)), slice(max(0, -dy), h - max(0, dy))
            xd, yd = slice(max(0, dx), w - max(0, -dx)), slice(max(0, dy), h - max(0, -dy))
            ok = free[ys, xs] & free[yd, xd]
            if dx and dy:
                ok &= free[ys, xd] & free[yd, xs]
            rows.append(idx[ys, xs][ok])
            cols.append(idx[yd, xd][ok])
            vals.append(np.full(int(ok.sum()), SQRT2 if dx and dy else 1.0))
    data = np.concatenate(vals)
    return csr_matrix((data, (np.concatenate(rows), np.concatenate(cols))), shape=(h * w, h * w))


def octile_length(cells: np.ndarray) -> float:
    steps = np.abs(np.diff(np.asarray(cells), axis=0)).sum(axis=1)
    return float(np.count_nonzero(steps == 1) + SQRT2 * np.count_nonzero(steps == 2))


def is_nocut_path(blocked: np.ndarray, cells: np.ndarray) -> bool:
    """Whether a path of (ix, iy) cells uses only free cells and nocut steps."""
    c = np.asarray(cells)
    if blocked[c[:, 1], c[:, 0]].any():
        return False
    d = np.diff(c, axis=0)
    if np.abs(d).max(initial=0) > 1:
        return False
    diag = (d[:, 0] != 0) & (d[:, 1] != 0)
    a, b = c[:-1][diag], d[diag]
    return not (
        blocked[a[:, 1], a[:, 0] + b[:, 0]].any() or blocked[a[:, 1] + b[:, 1], a[:, 0]].any()
    )


# ------------------------------------------------------------------ methods
@dataclass
class Method:
    name: str
    run: Callable[[], dict]  # returns {"cells": (K, 2) or None, "cost": float, ...}
    rounds: int | None = None  # None: every round


def make_methods(case: Case, with_networkx: bool, setup: dict) -> list[Method]:
    import pyastar2d
    from skimage.graph import MCP_Geometric

    from crowdplan.maps.grid import OccupancyGrid
    from crowdplan.planners.astar import AStar, astar_grid
    from crowdplan.planners.base import Problem

    b, (sx, sy), (gx, gy) = case.blocked, case.start, case.goal
    methods = []

    def ours() -> dict:
        p = astar_grid(b, case.start, case.goal)
        return {"cells": p.cells, "cost": p.cost, "expansions": p.expansions}

    writable = np.array(b)  # writable: the kernel cannot trust it and reloads it every query

    def ours_new_mask() -> dict:
        p = astar_grid(writable, case.start, case.goal)
        return {"cells": p.cells, "cost": p.cost, "expansions": p.expansions}

    grid = OccupancyGrid(np.where(b, 100, 0).astype(np.int8), resolution=1.0, name=case.name)
    problem = Problem(grid, start=(sx + 0.5, sy + 0.5), goal=(gx + 0.5, gy + 0.5))
    grid.inflated_mask(0.0)  # the grid caches its mask, as in a navigation loop
    planner = AStar()

    def ours_plan() -> dict:
        r = planner.plan(problem)
        cells = grid.world_to_cell(r.positions)
        return {"cells": cells, "cost": r.cost.total, "expansions": r.stats.expansions}

    weights = np.where(b, np.inf, 1.0).astype(np.float32)

    def pyastar() -> dict:
        path = pyastar2d.astar_path(weights, (sy, sx), (gy, gx), allow_diagonal=True)
        cells = path[:, ::-1]
        return {"cells": cells, "cost": float(len(path) - 1)}  # its own (Chebyshev) cost

    mcp_costs = np.where(b, np.inf, 1.0)

    def skimage_mcp() -> dict:
        mcp = MCP_Geometric(mcp_costs, fully_connected=True)
        cum, _ = mcp.find_costs([(sy, sx)], [(gy, gx)])
        cells = np.asarray(mcp.traceback((gy, gx)))[:, ::-1]
        return {"cells": cells, "cost": float(cum[gy, gx])}

    t = time.perf_counter()
    graph = nocut_graph(b)
    setup["scipy graph build (nocut, one-off)"] = time.perf_counter() - t
    w = b.shape[1]
    s_idx, g_idx = sy * w + sx, gy * w + gx

    def scipy_dijkstra() -> dict:
        dist, pred = dijkstra(graph, indices=s_idx, return_predecessors=True)
        path = [g_idx]
        while path[-1] != s_idx:
            path.append(pred[path[-1]])
        flat = np.array(path[::-1])
        return {"cells": np.column_stack([flat % w, flat // w]), "cost": float(dist[g_idx])}

    methods += [
        Method("crowdplan astar_grid", ours),
        Method("crowdplan astar_grid, new mask", ours_new_mask),
        Method("crowdplan AStar.plan", ours_plan),
        Method(PYASTAR, pyastar),
        Method("skimage MCP_Geometric", skimage_mcp),
        Method("scipy dijkstra (search only)", scipy_dijkstra),
    ]
    if with_networkx:
        import networkx as nx

        t = time.perf_counter()
        coo = graph.tocoo()
        g_nx = nx.DiGraph()
        g_nx.add_weighted_edges_from(zip(coo.row.tolist(), coo.col.tolist(), coo.data.tolist()))
        setup["networkx graph build (one-off)"] = time.perf_counter() - t

        def octile(u: int, v: int) -> float:
            dx, dy = abs(u % w - v % w), abs(u // w - v // w)
            return max(dx, dy) + (SQRT2 - 1.0) * min(dx, dy)

        def networkx_astar() -> dict:
            path = nx.astar_path(g_nx, s_idx, g_idx, heuristic=octile, weight="weight")
            flat = np.array(path)
            return {"cells": np.column_stack([flat % w, flat // w]), "cost": octile_length(
                np.column_stack([flat % w, flat // w]))}  # fmt: skip

        methods.append(Method("networkx astar_path", networkx_astar, rounds=3))
    return methods


# ------------------------------------------------------------------ running
@dataclass
class Row:
    times: list[float] = field(default_factory=list)
    ratios: list[float] = field(default_factory=list)
    result: dict = field(default_factory=dict)


def run_case(case: Case, rounds: int, with_networkx: bool) -> tuple[dict[str, Row], dict]:
    setup: dict = {}
    methods = make_methods(case, with_networkx, setup)
    rows = {m.name: Row() for m in methods}
    for m in methods:  # warm-up: JIT, caches, first-touch of memory
        rows[m.name].result = m.run()
    for r in range(rounds):
        order = methods[r % len(methods) :] + methods[: r % len(methods)]
        times = {}
        for m in order:
            if m.rounds is not None and r >= m.rounds:
                continue
            t = time.perf_counter()
            m.run()
            times[m.name] = time.perf_counter() - t
        for name, t in times.items():
            rows[name].times.append(t)
            rows[name].ratios.append(t / times[PYASTAR])
    return rows, setup


def table(case: Case, rows: dict[str, Row], setup: dict) -> list[str]:
    ref = rows["scipy dijkstra (search only)"].result["cost"]
    h, w = case.blocked.shape
    out = [
        f"### {case.name} ({w}x{h}, blocked {case.blocked.mean():.1%}, "
        f"start {case.start} goal {case.goal}, nocut optimum {ref:.3f})",
        "",
        "| method | median ms | min | max | n | ratio vs pyastar2d (median, same round) "
        "| octile length | nocut path | = nocut optimum | expansions |",
        "|---|---:|---:|---:|---:|---:|---:|:--:|:--:|---:|",
    ]
    for name, row in rows.items():
        t = np.array(row.times) * 1e3
        cells = row.result["cells"]
        length = octile_length(cells)
        nocut = is_nocut_path(case.blocked, cells)
        optimal = "yes" if nocut and abs(length - ref) <= 1e-6 * max(1.0, ref) else "no"
        exp = row.result.get("expansions", "")
        out.append(
            f"| {name} | {np.median(t):.1f} | {t.min():.1f} | {t.max():.1f} | {len(t)} "
            f"| {np.median(row.ratios):.2f} | {length:.3f} | {'yes' if nocut else 'no'} "
            f"| {optimal} | {exp} |"
        )
    out.append("")
    for k, v in setup.items():
        out.append(f"{k}: {v * 1e3:.0f} ms")
    out.append("")
    return out


# ------------------------------------------------ compile time and memory
_JIT_PROBE = """
import time, numpy as np
t0 = time.perf_counter()
from crowdplan.planners.astar import astar_grid
t1 = time.perf_counter()
astar_grid(np.zeros((64, 64), bool), (0, 0), (63, 63))
t2 = time.perf_counter()
astar_grid(np.zeros((64, 64), bool), (0, 0), (63, 63))
t3 = time.perf_counter()
print(t1 - t0, t2 - t1, t3 - t2)
"""

_MEMORY_PROBE = """
import sys, numpy as np
sys.path.insert(0, {bench!r})
from astar_vs_peers import random_map, corner_case
from crowdplan.planners.astar import astar_grid
def status(key):
    for line in open("/proc/self/status"):
        if line.startswith(key):
            return int(line.split()[1]) / 1024
case = corner_case("random_4096", random_map(4096), 4)
astar_grid(np.zeros((8, 8), bool), (0, 0), (7, 7))  # compile / load the kernels
before = status("VmRSS:")
try:
    with open("/proc/self/clear_refs", "w") as f:
        f.write("5")  # reset the peak-RSS counter, so the peak is the query's
    reset = True
except OSError:
    reset = False
p = astar_grid(case.blocked, case.start, case.goal)
print(before, status("VmHWM:"), reset, p.expansions, p.cost)
"""


def jit_times() -> dict:
    """Import and first-call times in fresh processes: cold (empty cache) and cached."""
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for label in ("cold (empty numba cache)", "cached"):
            res = subprocess.run([sys.executable, "-c", _JIT_PROBE], env=env, check=True,
                                 capture_output=True, text=True)  # fmt: skip
            out[label] = [float(v) for v in res.stdout.split()]
    return out


def memory_probe() -> dict:
    code = _MEMORY_PROBE.format(bench=str(Path(__file__).resolve().parent))
    res = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    before, peak, reset, expansions, cost = res.stdout.split()
    return {"rss_before_mb": float(before), "peak_rss_mb": float(peak),
            "peak_is_query_only": reset == "True", "expansions": int(expansions),
            "cost": float(cost)}  # fmt: skip


# --------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="512 maps only, 3 rounds")
    parser.add_argument("--rounds", type=int, default=7, help="timed rounds per map (default 7)")
    parser.add_argument(
        "--movingai-dir",
        type=Path,
        default=REPO / "tests" / "data" / "movingai",
        help="folder with the MovingAI map (default tests/data/movingai)",
    )
    parser.add_argument("--movingai-map", default="maze512-32-9.map",
                        help="MovingAI map to use, upscaled for the larger sizes")  # fmt: skip
    parser.add_argument("--sizes", type=int, nargs="+", default=None,
                        help="map sizes (default 512 2048; --quick: 512)")  # fmt: skip
    parser.add_argument("--no-memory", action="store_true", help="skip the 4096x4096 memory probe")
    parser.add_argument("--json", type=Path, help="also write the results to this JSON file")
    args = parser.parse_args(argv)
    sizes = args.sizes or ([512] if args.quick else [512, 2048])
    rounds = 3 if args.quick and args.rounds == 7 else args.rounds

    import numba
    import pyastar2d  # noqa: F401
    import scipy
    import skimage

    versions = {"python": platform.python_version(), "numpy": np.__version__,
                "numba": numba.__version__, "scipy": scipy.__version__,
                "skimage": skimage.__version__}  # fmt: skip
    lines = [f"# crowdplan A* vs peers ({rounds} rounds, interleaved, rotating order)", "",
             "versions: " + ", ".join(f"{k} {v}" for k, v in versions.items()), ""]  # fmt: skip
    print("\n".join(lines), flush=True)
    results: dict = {"versions": versions, "rounds": rounds, "cases": {}}
    summary = []
    for case in build_cases(sizes, args.movingai_dir, args.movingai_map):
        rows, setup = run_case(case, rounds, with_networkx=case.blocked.shape[0] <= 512)
        block = table(case, rows, setup)
        print("\n".join(block), flush=True)
        lines += block
        ours, nx_row = rows["crowdplan astar_grid"], rows.get("networkx astar_path")
        nx_ratio = None
        if nx_row is not None:  # per-round ratios, like the others
            nx_ratio = float(np.median(np.array(nx_row.times) / ours.times[: len(nx_row.times)]))
        summary.append((case.name, float(np.median(ours.ratios)), nx_ratio))
        results["cases"][case.name] = {
            name: {"times_s": row.times, "ratios_vs_pyastar2d": row.ratios,
                   "octile_length": octile_length(row.result["cells"]),
                   "expansions": row.result.get("expansions")}
            for name, row in rows.items()
        }  # fmt: skip
        results["cases"][case.name]["setup_s"] = setup

    jit = jit_times()
    block = ["### numba JIT (fresh processes, 64x64 map)", ""]
    block += ["| phase | import s | first call s | second call s |", "|---|---:|---:|---:|"]
    block += [f"| {k} | {v[0]:.3f} | {v[1]:.3f} | {v[2]:.4f} |" for k, v in jit.items()]
    block.append("")
    results["jit"] = jit
    if not args.no_memory:
        mem = memory_probe()
        results["memory_4096"] = mem
        what = "the query's own peak" if mem["peak_is_query_only"] else "process peak"
        block += ["### memory, one query on random_4096 (fresh process)", "",
                  f"RSS before the query {mem['rss_before_mb']:.0f} MB; peak RSS during it "
                  f"{mem['peak_rss_mb']:.0f} MB ({what}; target < 500 MB); "
                  f"{mem['expansions']} expansions, cost {mem['cost']:.3f}", ""]  # fmt: skip
    block += ["### targets", "", "| map | crowdplan / pyastar2d (target <= 1.5) "
              "| networkx / crowdplan (target >= 20) |", "|---|---:|---:|"]  # fmt: skip
    block += [f"| {n} | {r:.2f} | {'-' if x is None else f'{x:.0f}'} |" for n, r, x in summary]
    print("\n".join(block), flush=True)
    lines += block
    if args.json:
        tmp = args.json.with_name(args.json.name + ".tmp")
        tmp.write_text(json.dumps(results, indent=1, default=float))
        tmp.replace(args.json)  # written whole or not at all
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
