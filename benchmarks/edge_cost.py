"""Edge-cost throughput: crowdplan's compiled batch traversal against plain Python.

Compares, on the same random segments over the same crowd-probability field:

* ``crowdplan`` -- ``crowdplan.costmaps.edge_costs`` (numba kernel over a batch),
  both edge forms;
* ``python A&W`` -- a textbook scalar Amanatides-Woo walk in pure Python, one
  segment at a time (what a planner without a kernel would run).

Rounds interleave the methods and rotate their order; the ratio is taken
inside each round and the median is printed. The first (compile) call is
timed separately. Also times the human-prediction step the planners pay per
replan: 50 people predicted 5 s ahead at 0.4 s and at 0.1 s steps.

Usage::

    python benchmarks/edge_cost.py               # 20 000 segments, 7 rounds
    python benchmarks/edge_cost.py --quick       # a smoke run
    python benchmarks/edge_cost.py --json out.json
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time

import numpy as np

from crowdplan.costmaps import edge_costs
from crowdplan.maps.grid import OccupancyGrid


def python_amanatides_woo(values, res, x0, y0, x1, y1) -> float:
    """Length-weighted sum of ``values`` along one segment, scalar Amanatides-Woo."""
    u0, v0, u1, v1 = x0 / res, y0 / res, x1 / res, y1 / res
    du, dv = u1 - u0, v1 - v0
    length = math.hypot(du, dv)
    ix, iy = math.floor(u0), math.floor(v0)
    end_x, end_y = math.floor(u1), math.floor(v1)
    step_x = 1 if du > 0 else -1
    step_y = 1 if dv > 0 else -1
    inf = float("inf")
    t_dx = abs(1.0 / du) if du != 0 else inf
    t_dy = abs(1.0 / dv) if dv != 0 else inf
    t_mx = ((ix + (du > 0)) - u0) / du if du != 0 else inf
    t_my = ((iy + (dv > 0)) - v0) / dv if dv != 0 else inf
    t, total = 0.0, 0.0
    while True:
        t_next = min(t_mx, t_my, 1.0)
        total += values[iy, ix] * (t_next - t) * length
        if t_next >= 1.0 or (ix == end_x and iy == end_y):
            break
        t = t_next
        if t_mx < t_my:
            ix += step_x
            t_mx += t_dx
        else:
            iy += step_y
            t_my += t_dy
    return total


def segments(n: int, seed: int, size_m: float, mean_len: float) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    a = rng.uniform(0.5, size_m - 0.5, size=(n, 2))
    step = rng.normal(size=(n, 2))
    step *= (rng.exponential(mean_len, n) / np.linalg.norm(step, axis=1))[:, None]
    b = np.clip(a + step, 0.01, size_m - 0.01)
    return a, b


def time_call(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def bench_traversal(args) -> dict:
    grid = OccupancyGrid(np.zeros((args.cells, args.cells), np.int8), resolution=0.05)
    size = grid.size_m[0]
    values = np.random.default_rng(1).random(grid.shape)
    a, b = segments(args.segments, 2, size, args.mean_length)
    n_py = max(200, args.segments // 20)  # the Python loop is slow: time a subset

    compile_s = time_call(lambda: edge_costs(values, grid, a[:2], b[:2]))
    compile_s += time_call(lambda: edge_costs(values, grid, a[:2], b[:2], form="sum"))
    ours = edge_costs(values, grid, a[:n_py], b[:n_py])
    ref = [python_amanatides_woo(values, 0.05, *p, *q) for p, q in zip(a[:n_py], b[:n_py])]
    agree = float(np.max(np.abs(ours - np.array(ref))))

    methods = {
        "crowdplan length_weighted": lambda: edge_costs(values, grid, a, b),
        "crowdplan sum": lambda: edge_costs(values, grid, a, b, form="sum"),
        "python A&W (scalar loop)": lambda: [
            python_amanatides_woo(values, 0.05, *p, *q) for p, q in zip(a[:n_py], b[:n_py])
        ],
    }
    counts = {"python A&W (scalar loop)": n_py}
    rates: dict[str, list[float]] = {k: [] for k in methods}
    ratios: list[float] = []
    names = list(methods)
    for r in range(args.rounds):
        order = names[r % len(names) :] + names[: r % len(names)]
        this_round = {}
        for name in order:
            seconds = time_call(methods[name])
            this_round[name] = counts.get(name, args.segments) / seconds
            rates[name].append(this_round[name])
        ratios.append(this_round[names[0]] / this_round[names[2]])
    return {
        "segments": args.segments,
        "python_segments": n_py,
        "mean_length_m": args.mean_length,
        "grid": f"{args.cells}x{args.cells} at 0.05 m",
        "compile_s": compile_s,
        "max_abs_difference_vs_python": agree,
        "median_segments_per_s": {k: statistics.median(v) for k, v in rates.items()},
        "median_speedup_vs_python": statistics.median(ratios),
    }


def bench_prediction(args) -> dict:
    from crowdplan.humans.prediction import LinearHumanModel
    from crowdplan.humans.state import Pedestrians

    rng = np.random.default_rng(3)
    people = Pedestrians(
        ids=np.arange(50),
        positions=rng.uniform(0, 30, (50, 2)),
        velocities=rng.normal(0, 0.8, (50, 2)),
        radii=np.full(50, 0.3),
    )
    out = {}
    for tau in (0.4, 0.1):
        model = LinearHumanModel(tau=tau)
        steps = round(5.0 / tau)
        model.predict(people, steps=steps)  # warm up
        times = [time_call(lambda m=model, s=steps: m.predict(people, steps=s)) for _ in range(51)]
        out[f"predict 50 people, 5 s at {tau} s steps ({steps} steps)"] = statistics.median(times)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--segments", type=int, default=20000)
    parser.add_argument("--mean-length", type=float, default=1.0, help="mean segment length, m")
    parser.add_argument("--cells", type=int, default=600, help="grid side in cells")
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--quick", action="store_true", help="2 000 segments, 3 rounds")
    parser.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    args = parser.parse_args()
    if args.quick:
        args.segments, args.rounds = 2000, 3
    result = {"traversal": bench_traversal(args), "prediction_s": bench_prediction(args)}
    t = result["traversal"]
    print(f"## Edge cost, {t['segments']} segments (mean {t['mean_length_m']} m), {t['grid']}\n")
    print("| method | median segments/s |\n|---|---:|")
    for name, rate in t["median_segments_per_s"].items():
        print(f"| {name} | {rate:,.0f} |")
    print(
        f"\nmedian speed-up of crowdplan (length_weighted) over the Python loop, same round: "
        f"**{t['median_speedup_vs_python']:.0f}x**"
    )
    print(
        f"compile (first call, both forms): {t['compile_s']:.2f} s; largest difference "
        f"against the Python loop: {t['max_abs_difference_vs_python']:.2e}\n"
    )
    print("| prediction | median time |\n|---|---:|")
    for name, seconds in result["prediction_s"].items():
        print(f"| {name} | {seconds * 1e3:.3f} ms |")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(result, f, indent=2)


if __name__ == "__main__":
    main()
