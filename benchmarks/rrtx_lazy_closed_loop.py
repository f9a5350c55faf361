"""RRTX's lazy refresh in closed loop: the same runs with ``lazy_refresh`` on and off.

The social-navigation campaign's RRTX runs (``crowdplan.bench.social_nav``: crossing,
head-on corridor and circle crossing, the navigator's closed-loop rules, the campaign's
RRTX options), once with the lazy refresh (``RRTXConfig.lazy_refresh``, the default) and
once with every edge a refresh takes costed, in one process, run after run. Both must
drive the same runs (the lazy refresh gives the eager one's costs and parents to the
bit): every row's outcome, time to goal, minimum distance to people and final state are
compared, and the plan-call times (wall seconds, the simulator's ``planning_time_*``)
and the CPU seconds of each run are printed side by side with their ratio.

    python benchmarks/rrtx_lazy_closed_loop.py                      # 20 people, seeds 0-2
    python benchmarks/rrtx_lazy_closed_loop.py --people 10 --seeds 5 --json out.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from crowdplan.bench.social_nav import RRTX_OPTIONS, SCENARIOS, run_config
from crowdplan.fileio import atomic_write_bytes
from crowdplan.sim import simulate

_SAME = ("outcome", "time_to_goal", "min_distance_to_people", "people_collisions")


def one_run(scenario: str, people: int, seed: int, lazy: bool, limit: float) -> dict:
    """One closed-loop RRTX run: its metrics, final state and CPU seconds."""
    options = {**RRTX_OPTIONS, "lazy_refresh": lazy}
    cfg = run_config(scenario, people, seed, "rrtx", limit, rrtx_options=options)
    c0 = time.process_time()
    result = simulate(cfg, False)
    row = {k: result.metrics.get(k) for k in (*_SAME, "planning_time_median", "planning_time_p95")}
    row["final_state"] = result.states[-1].tolist()
    row["cpu_s"] = time.process_time() - c0
    return row


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS), choices=SCENARIOS)
    ap.add_argument("--people", type=int, default=20)
    ap.add_argument("--seeds", type=int, default=3, help="seeds 0 .. N-1 per scenario")
    ap.add_argument("--time-limit", type=float, default=60.0, help="simulated seconds per run")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    simulate(run_config("circle", 5, 0, "rrtx", 2.0), False)  # numba kernels, untimed
    rows = []
    print(
        f"{'scenario':>9} {'seed':>4} {'same':>5} {'outcome':>8} {'to goal s':>9} "
        f"{'plan med on/off s':>17} {'plan p95 on/off s':>17} {'CPU on/off s':>13} {'ratio':>6}"
    )
    for scenario in args.scenarios:
        for seed in range(args.seeds):
            on = one_run(scenario, args.people, seed, True, args.time_limit)
            off = one_run(scenario, args.people, seed, False, args.time_limit)
            same = all(on[k] == off[k] for k in (*_SAME, "final_state"))
            rows.append({"scenario": scenario, "seed": seed, "same": same, "on": on, "off": off})
            print(
                f"{scenario:>9} {seed:>4} {same!s:>5} {on['outcome']:>8} "
                f"{on['time_to_goal'] or float('nan'):>9.1f} "
                f"{on['planning_time_median']:>8.3f}/{off['planning_time_median']:<8.3f} "
                f"{on['planning_time_p95']:>8.3f}/{off['planning_time_p95']:<8.3f} "
                f"{on['cpu_s']:>6.1f}/{off['cpu_s']:<6.1f} {off['cpu_s'] / on['cpu_s']:>5.2f}x",
                flush=True,
            )
    cpu_on = sum(r["on"]["cpu_s"] for r in rows)
    cpu_off = sum(r["off"]["cpu_s"] for r in rows)
    med = [r["off"]["planning_time_median"] / r["on"]["planning_time_median"] for r in rows]
    print(
        f"\n{sum(r['same'] for r in rows)} of {len(rows)} runs the same; CPU {cpu_on:.1f} s on, "
        f"{cpu_off:.1f} s off ({cpu_off / cpu_on:.2f}x); plan-call median off/on: median "
        f"{float(np.median(med)):.2f}x"
    )
    if args.json:
        meta = {"argv": sys.argv[1:], "rrtx_options": RRTX_OPTIONS, "people": args.people}
        out = {"runs": rows, "meta": meta}
        atomic_write_bytes(args.json, json.dumps(out, indent=2).encode())
    return 0 if all(r["same"] for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
