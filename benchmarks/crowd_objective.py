"""OMPL RRT* throughput with the crowd objective against the length objective, side by side.

Usage::

    python benchmarks/crowd_objective.py                     # 7 rounds, both neighbour modes
    python benchmarks/crowd_objective.py --rounds 3 --modes radius --variants crowd
    python benchmarks/crowd_objective.py --calls             # motionCost calls per vertex
    python benchmarks/crowd_objective.py --per-call          # ns per motionCost call from C++

The map and query are those of the speed section of
``benchmarks/sampling_planners.py`` (``forest_512``: 150 random discs on
512 x 512 cells at 0.05 m, a 5 m band of 2 per metre crowd cost, corner to
corner), planned through :mod:`crowdplan.planners.rrtstar` for ``--seconds``
each (same Python validity lookup, same motion-checking resolution). Each
round runs every variant once, in the same order, with the round's seed, so
a round's ratios compare runs on the same machine load. Reported per variant
and neighbour mode: median vertices/s (``tree_size / time_s``, as the speed
section counts them) and the ratio to the length objective of the same round
(median [min, max]).

Variants (``--variants``, comma-separated; ``length`` always runs):

``length``
    OMPL's C++ ``PathLengthOptimizationObjective`` (no cost layer).
``crowd``
    crowdplan's crowd objective as shipped (length + exact crowd traversal).
``crowd-dispatch``
    The same kernel called through numba's dispatcher instead of its
    compiled entry point (what the entry point saves).
``crowd-traversal``
    The objective before the summed-area-table shortcut: numba's dispatcher
    and the full traversal on every call (crowdplan up to commit c30d5d5).
``python-length``
    A Python ``motionCost`` returning only the length (four state reads,
    ``math.hypot`` and a ``Cost``): what any Python objective pays for the
    binding crossing, a ceiling for the crowd objective's ratio.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from ompl import base as ob

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from sampling_planners import forest_512  # noqa: E402

from crowdplan.core import PlanningError  # noqa: E402
from crowdplan.costmaps.edge_kernels import edge_cost, edge_cost_packed  # noqa: E402
from crowdplan.planners import rrtstar  # noqa: E402
from crowdplan.planners.base import Problem, make_planner  # noqa: E402

VARIANTS = ["crowd", "crowd-dispatch", "crowd-traversal", "python-length"]


class _DispatchObjective(rrtstar._CrowdObjective):
    """The shipped kernel through numba's dispatcher (type dispatch on every call)."""

    def __init__(self, si: ob.SpaceInformation, per_metre: np.ndarray, res: float) -> None:
        super().__init__(si, per_metre, res)
        self._kernel = edge_cost_packed

    # The bindings dispatch only methods of the instantiated class itself.
    def stateCost(self, s: ob.State) -> ob.Cost:
        return self._identity

    def motionCost(self, s1: ob.State, s2: ob.State) -> ob.Cost:
        return ob.Cost(self._kernel(self._data, s1[0], s1[1], s2[0], s2[1], self._inv, self._res))

    def motionCostHeuristic(self, s1: ob.State, s2: ob.State) -> ob.Cost:
        return ob.Cost(math.hypot(s2[0] - s1[0], s2[1] - s1[1]))


class _TraversalObjective(ob.OptimizationObjective):
    """The objective as it was: dispatcher call and full traversal for every edge."""

    def __init__(self, si: ob.SpaceInformation, per_metre: np.ndarray, res: float) -> None:
        super().__init__(si)
        self._values = np.ascontiguousarray(per_metre, dtype=np.float64)
        self._res, self._inv = res, 1.0 / res
        self._identity = ob.Cost(0.0)
        self.setCostThreshold(ob.Cost(0.0))
        edge_cost(self._values, 0.0, 0.0, 0.0, 0.0, self._inv, res)  # load outside the solve

    def stateCost(self, s: ob.State) -> ob.Cost:
        return self._identity

    def motionCost(self, s1: ob.State, s2: ob.State) -> ob.Cost:
        return ob.Cost(edge_cost(self._values, s1[0], s1[1], s2[0], s2[1], self._inv, self._res))

    def motionCostHeuristic(self, s1: ob.State, s2: ob.State) -> ob.Cost:
        return ob.Cost(math.hypot(s2[0] - s1[0], s2[1] - s1[1]))


class _PythonLengthObjective(ob.OptimizationObjective):
    """Length only, in Python: the cost of the binding crossing alone."""

    def __init__(self, si: ob.SpaceInformation, per_metre: np.ndarray, res: float) -> None:
        super().__init__(si)
        self._identity = ob.Cost(0.0)
        self.setCostThreshold(ob.Cost(0.0))

    def stateCost(self, s: ob.State) -> ob.Cost:
        return self._identity

    def motionCost(self, s1: ob.State, s2: ob.State) -> ob.Cost:
        return ob.Cost(math.hypot(s2[0] - s1[0], s2[1] - s1[1]))

    def motionCostHeuristic(self, s1: ob.State, s2: ob.State) -> ob.Cost:
        return ob.Cost(math.hypot(s2[0] - s1[0], s2[1] - s1[1]))


_CLASSES = {
    "crowd": None,
    "crowd-dispatch": _DispatchObjective,
    "crowd-traversal": _TraversalObjective,
    "python-length": _PythonLengthObjective,
}


@contextlib.contextmanager
def _objective(variant: str) -> Iterator[None]:
    """Plan with ``variant``'s objective class in place of the shipped one."""
    shipped = rrtstar._CrowdObjective
    replacement = _CLASSES[variant]
    if replacement is not None:
        rrtstar._CrowdObjective = replacement
    try:
        yield
    finally:
        rrtstar._CrowdObjective = shipped


def run(variant: str, k_nearest: bool, seed: int, seconds: float) -> float:
    """Vertices per second of one RRT* run (unsolved runs count too)."""
    grid, cost = forest_512()
    field = None if variant == "length" else cost
    problem = Problem(grid, (0.3, 0.3), (25.3, 25.3), cost=field, time_limit=seconds, seed=seed)
    with _objective(variant if variant != "length" else "crowd"):
        try:
            stats = make_planner("rrtstar", k_nearest=k_nearest).plan(problem).stats
        except PlanningError as e:  # unsolved: the exception carries the stats
            stats = e.stats
    return stats.tree_size / stats.time_s


def count_calls(k_nearest: bool, seconds: float) -> dict:
    """motionCost calls per vertex and the share of edges meeting no crowd cost (cost = length)."""
    grid, cost = forest_512()
    counts = {"calls": 0, "shortcut": 0}
    shipped = rrtstar._CrowdObjective

    class Counting(shipped):
        def stateCost(self, s: ob.State) -> ob.Cost:
            return self._identity

        def motionCost(self, s1: ob.State, s2: ob.State) -> ob.Cost:
            c = shipped.motionCost(self, s1, s2)  # not the module's name: patched below
            counts["calls"] += 1
            counts["shortcut"] += c.value() == math.hypot(s2[0] - s1[0], s2[1] - s1[1])
            return c

        def motionCostHeuristic(self, s1: ob.State, s2: ob.State) -> ob.Cost:
            return ob.Cost(math.hypot(s2[0] - s1[0], s2[1] - s1[1]))

    rrtstar._CrowdObjective = Counting
    try:
        problem = Problem(grid, (0.3, 0.3), (25.3, 25.3), cost=cost, time_limit=seconds, seed=1)
        try:
            stats = make_planner("rrtstar", k_nearest=k_nearest).plan(problem).stats
        except PlanningError as e:
            stats = e.stats
    finally:
        rrtstar._CrowdObjective = shipped
    return {
        "vertices": stats.tree_size,
        "calls_per_vertex": counts["calls"] / max(stats.tree_size, 1),
        "length_only_share": counts["shortcut"] / max(counts["calls"], 1),
    }


def per_call(rounds: int, steps: int = 20000, step: float = 1.45) -> dict[str, float]:
    """Nanoseconds per ``motionCost`` call made from C++, per variant (median over rounds).

    ``PathGeometric.cost`` sums the objective's ``motionCost`` over a path's
    segments in C++, so timing it over a long path measures one crossing plus
    the edge cost, without the planner around it. The path is a seeded random
    walk of ``step`` metres (the median RRT* neighbour distance on this map in
    radius mode) over ``forest_512``'s crowd field.
    """
    from ompl import geometric as og

    grid, cost = forest_512()
    res = grid.resolution
    space = ob.RealVectorStateSpace(2)
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(0.0)
    bounds.setHigh(grid.width * res)
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(lambda s: True)
    si.setup()
    rng = np.random.default_rng(0)
    path = og.PathGeometric(si)
    x, y = 12.0, 12.0
    for _ in range(steps + 1):
        state = si.allocState()
        state[0], state[1] = x, y
        path.append(state)
        while True:
            a = rng.uniform(0.0, 2.0 * math.pi)
            nx, ny = x + step * math.cos(a), y + step * math.sin(a)
            if 0.5 < nx < grid.width * res - 0.5 and 0.5 < ny < grid.height * res - 0.5:
                x, y = nx, ny
                break
    objectives = {"length (C++)": ob.PathLengthOptimizationObjective(si)}
    for v in VARIANTS:
        cls = _CLASSES[v] or rrtstar._CrowdObjective
        objectives[v] = cls(si, cost, res)
    times: dict[str, list[float]] = {k: [] for k in objectives}
    for _ in range(rounds):
        for k, objective in objectives.items():
            t = time.perf_counter()
            path.cost(objective)
            times[k].append(time.perf_counter() - t)
    out = {k: float(np.median(t)) / steps * 1e9 for k, t in times.items()}
    del objectives, path  # no Python-subclassed OMPL object left at exit
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--seconds", type=float, default=1.0)
    parser.add_argument("--modes", default="radius,k-nearest")
    parser.add_argument("--variants", default=",".join(VARIANTS))
    parser.add_argument("--calls", action="store_true", help="count motionCost calls instead")
    parser.add_argument(
        "--per-call", action="store_true", help="time motionCost calls from C++ instead"
    )
    args = parser.parse_args(argv)
    modes = args.modes.split(",")
    for mode in modes:
        if mode not in ("radius", "k-nearest"):
            parser.error(f"--modes: unknown mode {mode!r} (radius, k-nearest)")
    if args.per_call:
        print("| objective | ns per motionCost call from C++ (median) |\n|---|---:|")
        for k, ns in per_call(args.rounds).items():
            print(f"| {k} | {ns:.0f} |")
        return
    if args.calls:
        for mode in modes:
            print(mode, count_calls(mode == "k-nearest", args.seconds))
        return
    variants = ["length"] + [v for v in args.variants.split(",") if v != "length"]
    for v in variants[1:]:
        if v not in _CLASSES:
            parser.error(f"--variants: unknown variant {v!r} ({', '.join(VARIANTS)})")
    run("crowd", False, 1, 0.2)  # load every compiled kernel before the first timed round
    print("| neighbours | variant | vertices/s (median) | ratio to length, same round |")
    print("|---|---|---:|---:|")
    for mode in modes:
        rates: dict[str, list[float]] = {v: [] for v in variants}
        for r in range(args.rounds):
            for v in variants:
                rates[v].append(run(v, mode == "k-nearest", r + 1, args.seconds))
        base = np.array(rates["length"])
        for v in variants:
            ratio = np.array(rates[v]) / base
            print(
                f"| {mode} | {v} | {np.median(rates[v]):.0f} | "
                f"{np.median(ratio):.2f} [{ratio.min():.2f}, {ratio.max():.2f}] |",
                flush=True,
            )


if __name__ == "__main__":
    main()
