"""Crowd-simulation speed and separation: ORCA (pyrvo) beside the numpy social force.

For each scenario a crowd of ``--n`` people (default 50) is simulated for
``--duration`` seconds (60) at ``--dt`` (0.1 s) steps, ``--repeats`` times (5)
with each backend. Reported per scenario and backend:

* the median wall time of the step loop (``reset`` excluded, it is reported
  apart: it builds the RVO2 obstacles or the wall field), with min and max;
* the ratio social force / ORCA of the medians;
* the minimum over the run of the pairwise gap ``|p_i - p_j| - r_i - r_j``
  (negative = overlapping discs) and of the centre distance;
* the number of goal arrivals (how much walking got done; a jammed crowd
  arrives rarely).

Runs are deterministic (seeded), so separation and arrivals are the same in
every repeat; only times vary.

Usage::

    python benchmarks/crowd_sim.py                 # markdown table
    python benchmarks/crowd_sim.py --repeats 9 --json crowd.json
    python benchmarks/crowd_sim.py --scenarios circle_crossing --n 100

Scenarios (sized so that 50 people fit): ``circle_crossing`` radius 8 m,
``square_crossing`` side 12 m, ``corridor_flow`` 40 m x 6 m, and
``random_destinations`` on the bundled station between its points of interest.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from importlib.metadata import version
from pathlib import Path

import numpy as np

from crowdplan.humans.scenarios import make_scenario
from crowdplan.humans.simulation import make_simulator, min_pairwise_gap

SIZES = {
    "circle_crossing": {"radius": 8.0},
    "square_crossing": {"side": 12.0},
    "corridor_flow": {"length": 40.0, "width": 6.0},
    "random_destinations": {},
}
BACKENDS = ("orca", "social_force")


def run_once(backend: str, scenario, steps: int, dt: float, seed: int) -> dict:
    """One run: step-loop time, reset time, separation and arrivals."""
    sim = make_simulator(backend)
    t0 = time.perf_counter()
    state = sim.reset(scenario, seed=seed)
    t_reset = time.perf_counter() - t0
    gap, centre = min_pairwise_gap(state), np.inf
    t0 = time.perf_counter()
    states = [sim.step(dt) for _ in range(steps)]
    t_steps = time.perf_counter() - t0
    for s in states:  # measured after the timed loop, so it does not count
        gap = min(gap, min_pairwise_gap(s))
        if len(s) > 1:
            d = np.linalg.norm(s.positions[:, None] - s.positions[None], axis=2)
            centre = min(centre, float(d[np.triu_indices(len(s), 1)].min()))
    return {
        "reset_s": t_reset,
        "steps_s": t_steps,
        "min_gap_m": gap,
        "min_centre_m": centre,
        "arrivals": int(sim.arrivals.sum()),
    }


def bench(args: argparse.Namespace) -> list[dict]:
    steps = round(args.duration / args.dt)
    rows = []
    for name in args.scenarios:
        scenario = make_scenario(name, args.n, seed=args.seed, **SIZES[name])
        for backend in BACKENDS:
            runs = [
                run_once(backend, scenario, steps, args.dt, args.seed) for _ in range(args.repeats)
            ]
            times = [r["steps_s"] for r in runs]
            rows.append(
                {
                    "scenario": name,
                    "backend": backend,
                    "n": scenario.n,
                    "steps": steps,
                    "median_s": statistics.median(times),
                    "min_s": min(times),
                    "max_s": max(times),
                    "reset_median_s": statistics.median(r["reset_s"] for r in runs),
                    "min_gap_m": runs[0]["min_gap_m"],
                    "min_centre_m": runs[0]["min_centre_m"],
                    "arrivals": runs[0]["arrivals"],
                    "deterministic": all(r["min_gap_m"] == runs[0]["min_gap_m"] for r in runs),
                }
            )
    return rows


def table(rows: list[dict]) -> str:
    orca = {r["scenario"]: r["median_s"] for r in rows if r["backend"] == "orca"}
    out = [
        "| scenario | backend | median s (min-max) | SF/ORCA | reset s | min gap m "
        "| min centre dist m | arrivals |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        ratio = r["median_s"] / orca[r["scenario"]] if r["backend"] != "orca" else 1.0
        out.append(
            f"| {r['scenario']} | {r['backend']} | {r['median_s']:.3f} "
            f"({r['min_s']:.3f}-{r['max_s']:.3f}) | {ratio:.2f} | {r['reset_median_s']:.3f} "
            f"| {r['min_gap_m']:+.4f} | {r['min_centre_m']:.3f} | {r['arrivals']} |"
        )
    return "\n".join(out)


def write_json(path: Path, payload: dict) -> None:
    """Write whole or not at all: a temporary file in the same folder, then rename."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            json.dump(payload, fh, indent=2)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=50, help="people per scenario (50)")
    parser.add_argument("--duration", type=float, default=60.0, help="simulated seconds (60)")
    parser.add_argument("--dt", type=float, default=0.1, help="time step, s (0.1)")
    parser.add_argument("--repeats", type=int, default=5, help="runs per backend (5)")
    parser.add_argument("--seed", type=int, default=0, help="scenario and simulator seed (0)")
    parser.add_argument("--scenarios", nargs="+", default=list(SIZES), choices=list(SIZES))
    parser.add_argument("--json", type=Path, help="also write the results to this file")
    args = parser.parse_args(argv)
    rows = bench(args)
    print(
        f"{args.n} people, {args.duration:g} s at {args.dt:g} s steps, {args.repeats} repeats; "
        f"pyrvo {version('pyrvo')}, numpy {np.__version__}, Python {platform.python_version()}, "
        f"{platform.machine()}\n"
    )
    print(table(rows))
    if args.json:
        meta = {
            "n": args.n,
            "duration_s": args.duration,
            "dt_s": args.dt,
            "repeats": args.repeats,
            "seed": args.seed,
            "pyrvo": version("pyrvo"),
            "numpy": np.__version__,
            "python": platform.python_version(),
            "machine": platform.machine(),
        }
        write_json(args.json, {"meta": meta, "results": rows})
        print(f"\nwrote {args.json}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
