"""RRTX replanning speed and static quality, against OMPL RRT* (a script, not a test).

Four parts (the default runs 1-3), on a 20 m x 8 m hall (robot radius 0.35 m, start
(1, 4), goal (19, 4)) with two offset walls across it (``--map open``: without them; in
the open hall the robot's direct edge to a goal node is already a near-optimal path,
which no tree beats by much),
people walking on straight lines (``--turn`` > 0: on circles, so their predictions go
stale) and bouncing off the hall's sides, so that all of them stay in it (``--crowd
leave``: they walk out of it, the setting of the v2-v7 figures, in which 8 of 20 were
left in the hall after 5 s and 1 after 12 s), the replanner called at 5 Hz and the
robot moved along the returned path.
Times are CPU seconds of this process (``time.process_time``; the planner is single
threaded), medians over updates; every ratio compares runs of the same process.

``--rules closed-loop`` (default) plans with the navigator's closed-loop settings
(``crowdplan.navigation.RRTX_CLOSED_LOOP``: plan speed 0.5 m/s, no fade of the people
cost past the prediction horizon, spread capped at 0.5 m, commitment, joined path,
re-timing, cone sampling and pruning, widespread repairs recomputed), what the
simulator runs, but with the window fixed at 60 s; ``--rules fade`` with
``RRTXConfig``'s defaults (people fade 1 s past the horizon, top speed 0.55 m/s), the
setting of the "Results with the fade" figures in ``benchmarks/README.md``.

1. **Space-time replanning** (``RRTXReplanner``, the simulator's default settings
   except ``max_nodes``/``initial_samples``): the tree is first grown to 2,000,
   5,000 and 10,000 nodes, then ``--updates`` updates follow. Per update: median and
   95th percentile of the CPU time, the median of the updates that refreshed the
   people prediction (the others keep it: ``RRTXConfig.prediction_tolerance``), how
   often that happened, edges costed (by the people-cost kernel) and deferred (left
   pending by the lazy refresh, ``--lazy-refresh``) and nodes repaired per refresh, the
   path cost.
   Beside it, **a fresh tree from scratch** on the same space, people and cost (RRTX
   itself: OMPL has no planner for this space and cost, see part 2) grown 100 samples
   at a time until its cost from the robot reaches the kept tree's, at the last
   ``--scratch-runs`` updates that refreshed the prediction (so both plan with the
   same one): its CPU time, and the ratio to the median update (and to the median
   refresh update). Target: at least 10x.
2. **Against RRT\\* from scratch.** OMPL's RRT* (``crowdplan.planners.rrtstar``) plans in
   (x, y) with a length objective only: it has neither a time axis nor the people cost, so
   the comparison runs in the plane, where both planners do have the same space and cost:
   RRTX in (x, y) (``RRTX`` with ``PlaneSpace``, length cost) keeps its tree while the
   people, as disc obstacles, move (one batch per update, repaired by the net change of the
   blocked edges: ``RRTX.move_obstacles``); at sampled updates OMPL RRT* plans from the
   robot's position on the map with the people's discs rasterised into it, and the time
   until its best cost first reaches RRTX's path length is read from its cost history (wall
   seconds scaled by that run's CPU/wall ratio). What differs: OMPL checks motions on the
   rasterised grid (the disc rounded out to whole cells), RRTX against exact discs; OMPL
   RRT* uses a goal bias of 0.05 and its range set to RRTX's ``delta``; RRTX's cost is the
   path from the robot's actual position. RRTX finishes a batch that would repair a
   tenth of its tree or more by one Dijkstra (``--recompute-fraction``, the closed-loop
   rules' value; ``none``: the paper's node-by-node repair only), and once its tree is
   exact every batch by a search, partial where the change is local
   (``docs/design/rrtx.md``, "Widespread changes"). ``--plane-seeds k``
   pools the walks of ``k`` seeds per cell (tree, people and OMPL seeds). An update
   without a path (someone stands on the goal: ``path`` counts the others) is timed but
   not compared. Target: RRTX at least 10x faster.
3. **Static quality**: nothing moves; RRTX (x, y) and OMPL RRT* get the same number of
   samples (RRTX: iterations of its main loop; RRT*: ``numIterations``), several seeds,
   on the empty hall and on a hall with two offset walls; median ratio of path lengths
   (RRTX / RRT*). Target: within 2 %.
4. **People-cost kernel** (``--parts 4``): after the first update of part 1's setting,
   every edge of the tree (what a refresh recomputes under the closed-loop rules: nearly
   all of them) is costed under the next update's people by ``PeopleCost.integrals`` and
   by the plain kernel (``PeopleCost._integrals(..., fast=False)``, the evaluation before
   the kernel's shortcuts, ``tests/test_rrtx_spaces.py``), alternately, in the same
   process: median CPU seconds of each, their ratio, and the largest relative difference
   of the edge costs (``SpaceTimeSpace.edge_costs``' weights).

    python benchmarks/rrtx_replanning.py                       # parts 1-3
    python benchmarks/rrtx_replanning.py --parts 4 --turn 0.3  # the people-cost kernel
    python benchmarks/rrtx_replanning.py --parts 1 --nodes 2000 --people 10 20
    python benchmarks/rrtx_replanning.py --quick               # small, for a smoke run
    python benchmarks/rrtx_replanning.py --json out.json
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import json
import math
import sys
import time

import numpy as np

from crowdplan.core import PlannerTimedOut
from crowdplan.fileio import atomic_write_bytes
from crowdplan.humans import Pedestrians
from crowdplan.maps.grid import OccupancyGrid
from crowdplan.navigation import RRTX_CLOSED_LOOP
from crowdplan.planners.base import Problem
from crowdplan.planners.rrtstar import OMPLPlannerConfig, RRTstarPlanner
from crowdplan.planners.rrtx import (
    ROOT,
    RRTX,
    PlaneSpace,
    RRTXConfig,
    RRTXPlanner,
    RRTXReplanner,
)

START, GOAL = (1.0, 4.0), (19.0, 4.0)
ROBOT_RADIUS = 0.35
PERSON_RADIUS = 0.3
HALL_SIZE = (20.0, 8.0)  # m, the extent of hall()
STAY = True  # people bounce off the hall's sides (--crowd stay), set by main()
HALL: OccupancyGrid  # the map of parts 1 and 2 (--map), set by main()
RULES: dict = {}  # RRTXConfig fields of part 1 (--rules), set by main()
PLANE_RECOMPUTE: float | None = None  # part 2's recompute_fraction, set by main()


def hall(walls: bool = False) -> OccupancyGrid:
    data = np.zeros((round(HALL_SIZE[1] / 0.1), round(HALL_SIZE[0] / 0.1)), np.int8)
    if walls:
        data[0:55, 70:72] = 100
        data[25:80, 130:132] = 100
    return OccupancyGrid(data, 0.1, name="hall 20 x 8 m" + (" walls" if walls else ""))


def crowd(n: int, seed: int, t: float, turn: float = 0.0) -> Pedestrians:
    """People's true state at ``t``: straight lines, or circles at turn rates in [-turn, turn]
    rad/s (``turn > 0``), bouncing off the hall's sides (``STAY``; else walking out of
    it). Nobody starts within 1.5 m of the robot's start."""
    rng = np.random.default_rng(seed)
    p0 = rng.uniform([2.5, 0.5], [18.0, 7.5], (n, 2))
    heading = rng.uniform(0, 2 * np.pi, n)
    speed = rng.uniform(0.5, 1.3, n)
    w = rng.uniform(-turn, turn, n) if turn > 0 else np.zeros(n)
    th = heading + w * t
    v = speed[:, None] * np.column_stack([np.cos(th), np.sin(th)])
    straight = np.abs(w) < 1e-12
    ws = np.where(straight, 1.0, w)
    arc = (
        np.column_stack([np.sin(th) - np.sin(heading), np.cos(heading) - np.cos(th)])
        * (speed / ws)[:, None]
    )
    line = t * v
    pos = p0 + np.where(straight[:, None], line, arc)
    if STAY:
        pos, v = _bounce(pos, v)
    return Pedestrians(np.arange(n), pos, v, radii=PERSON_RADIUS)


def _bounce(pos: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unbounded walks folded into the hall (discs inside its sides), as if each walker
    bounced off the sides like a mirror: position folded per axis, velocity sign-flipped
    on the mirrored stretches."""
    lo = np.full(2, PERSON_RADIUS)
    span = np.array(HALL_SIZE) - 2 * PERSON_RADIUS
    u = np.mod(pos - lo, 2 * span)
    back = u > span
    return lo + np.where(back, 2 * span - u, u), np.where(back, -v, v)


def _advance(path, t: float) -> np.ndarray:
    return np.array(
        [
            np.interp(t, path.times, path.positions[:, 0]),
            np.interp(t, path.times, path.positions[:, 1]),
        ]
    )


def warm_up() -> None:
    """Load (or compile) every numba kernel the timed runs use, outside the timings."""
    cfg = RRTXConfig(
        **{**RULES, "initial_samples": 200, "samples_per_update": 20, "max_nodes": 300}
    )
    planner = RRTXReplanner(HALL, goal=GOAL, robot_radius=ROBOT_RADIUS, config=cfg)
    for k in range(6):
        planner.update((*START, 0.0), crowd(5, 0, 0.2 * k, 0.5), 0.2 * k)
    tree = RRTX(PlaneSpace(HALL, ROBOT_RADIUS), GOAL, cfg, np.random.default_rng(0))
    tree.grow(200)
    tree.set_robot(np.array(START))
    oid = tree.add_obstacle((5.0, 4.0), 0.3)
    tree.move_obstacles({oid: ((5.2, 4.0), 0.3)})


# ----------------------------------------------------------------- part 1
def planning_cost(planner: RRTXReplanner, pose: np.ndarray) -> float:
    """The tree's cost from the robot's pose: robot edge plus ``lmc`` of its target node."""
    tree = planner.tree
    if tree is None or tree.v_bot < 0:
        return math.inf
    edge = tree._robot_edge(pose, np.array([tree.v_bot]))[0]
    return float(edge + tree.lmc[tree.v_bot])


def scratch_time_to(
    cfg: RRTXConfig, people: Pedestrians, pose: np.ndarray, t: float, target: float, limit: float
) -> tuple[float, int]:
    """CPU seconds a fresh RRTX (same space, people and cost) needs to reach ``target``,
    growing 100 samples at a time; ``(inf, nodes)`` if not within ``limit`` CPU seconds."""
    fresh = dataclasses.replace(cfg, initial_samples=0, max_nodes=10 * cfg.max_nodes)
    c0 = time.process_time()
    planner = RRTXReplanner(HALL, goal=GOAL, robot_radius=ROBOT_RADIUS, config=fresh)
    planner.update(pose, people, t)
    tree = planner.tree
    while time.process_time() - c0 < limit:
        tree.grow(100)
        tree.set_robot(pose)
        if planning_cost(planner, pose) <= target * (1 + 1e-9):
            return time.process_time() - c0, tree.n_alive - 1
    return math.inf, tree.n_alive - 1


def space_time_run(
    nodes: int, n: int, updates: int, seed: int, turn: float, compare: int, limit: float
) -> dict:
    cfg = RRTXConfig(**{**RULES, "seed": seed, "max_nodes": nodes, "initial_samples": 4 * nodes})
    planner = RRTXReplanner(HALL, goal=GOAL, robot_radius=ROBOT_RADIUS, config=cfg)
    pose, t = np.array([*START, 0.0]), 0.0
    c0 = time.process_time()
    path = planner.update(pose, crowd(n, seed, t, turn), t)
    first = time.process_time() - c0
    gc.collect()  # the garbage of the initial growth (later updates' own GC is timed)
    rows: list[tuple] = []
    scratch: list[tuple] = []
    for _ in range(updates):
        t += 1.0 / cfg.replan_rate
        if path.valid:
            pose = np.array([*_advance(path, t), 0.0])
        people = crowd(n, seed, t, turn)
        c0 = time.process_time()
        path = planner.update(pose, people, t)
        cpu_update = time.process_time() - c0
        s = path.stats
        # Against a fresh tree on the same people: only where this update refreshed them
        # (both trees then plan with the same prediction), the last `compare` such updates.
        if s["prediction_refreshed"] and len(rows) >= updates - 3 * compare:
            target = planning_cost(planner, pose)
            scratch.append(
                (len(rows), target, *scratch_time_to(cfg, people, pose, t, target, limit))
            )
            gc.collect()  # the fresh tree's garbage: collected here, not in a timed update
        rows.append(
            (
                cpu_update,
                s["prediction_refreshed"],
                s["edges_recomputed"],
                s["nodes_repaired"],
                path.valid,
                path.cost,
                s.get("edges_deferred", 0),
            )
        )
    cpu = np.array([r[0] for r in rows])
    refreshed = np.array([r[1] for r in rows])
    scratch = scratch[-compare:]
    scratch_s = [x[2] for x in scratch]
    return {
        "scratch_s_median": float(np.median(scratch_s)) if scratch else math.nan,
        "scratch_unreached": int(sum(1 for x in scratch_s if math.isinf(x))),
        "scratch_runs": len(scratch),
        "scratch_s": [round(x, 3) for x in scratch_s],
        "scratch_nodes_median": float(np.median([x[3] for x in scratch])) if scratch else 0.0,
        "ratio_vs_median": (float(np.median(scratch_s)) / float(np.median(cpu)))
        if scratch
        else math.nan,
        "ratio_vs_refresh": (float(np.median(scratch_s)) / float(np.median(cpu[refreshed])))
        if scratch and refreshed.any()
        else math.nan,
        "nodes": nodes,
        "people": n,
        "turn": turn,
        "tree_size": int(path.stats["tree_size"]),
        "first_cpu_s": first,
        "cpu_median_s": float(np.median(cpu)),
        "cpu_p95_s": float(np.percentile(cpu, 95)),
        "refresh_cpu_median_s": float(np.median(cpu[refreshed])) if refreshed.any() else math.nan,
        "refreshed_fraction": float(refreshed.mean()),
        "edges_per_refresh": float(np.median([r[2] for r in rows if r[1]]))
        if refreshed.any()
        else 0.0,
        "deferred_per_refresh": float(np.median([r[6] for r in rows if r[1]]))
        if refreshed.any()
        else 0.0,
        "repaired_median": float(np.median([r[3] for r in rows])),
        "cost_last": float(rows[-1][5]),
        "all_valid": all(r[4] for r in rows),
        "cpu_s": cpu.round(4).tolist(),
    }


# ----------------------------------------------------------------- part 2
def rasterised(grid: OccupancyGrid, people: Pedestrians) -> OccupancyGrid:
    """The grid with each person's disc marked occupied (every cell the disc touches)."""
    data = grid.data.copy()
    res = grid.resolution
    ys, xs = np.mgrid[0 : data.shape[0], 0 : data.shape[1]]
    cx, cy = (xs + 0.5) * res, (ys + 0.5) * res
    for (px, py), r in zip(people.positions, people.radii):
        # Distance from the centre to the cell's square below the radius: the disc touches it.
        dx = np.maximum(np.abs(cx - px) - res / 2, 0.0)
        dy = np.maximum(np.abs(cy - py) - res / 2, 0.0)
        data[np.hypot(dx, dy) < r] = 100
    return OccupancyGrid(data, res, name=grid.name + " + people")


def _blocked_start(tree: RRTX, pose: np.ndarray, people: Pedestrians) -> bool:
    d = np.hypot(*(people.positions - pose).T)
    return bool(np.any(d < people.radii + ROBOT_RADIUS + 0.1))


def rrtstar_time_to(problem: Problem, target: float, config: OMPLPlannerConfig) -> float:
    """CPU seconds until OMPL RRT*'s best cost first reaches ``target`` (inf: not in time);
    it stops there (``cost_threshold``) instead of planning on to the time limit."""
    reach = target * (1 + 1e-9)
    config = dataclasses.replace(config, cost_threshold=reach)
    c0, w0 = time.process_time(), time.perf_counter()
    try:
        result = RRTstarPlanner(config).plan(problem)
    except PlannerTimedOut:
        return math.inf
    scale = (time.process_time() - c0) / max(time.perf_counter() - w0, 1e-9)
    for seconds, cost in result.stats.extra["cost_over_time"]:
        if cost <= reach:
            return seconds * min(scale, 1.0)
    return math.inf


def plane_run(
    nodes: int, n: int, updates: int, seeds: list[int], compare_every: int, limit: float
) -> dict:
    """One cell of part 2: the walks of ``seeds`` (tree, people, OMPL seeds) pooled."""
    rows: list[tuple[float, float, float]] = []
    sizes = []
    for seed in seeds:
        walk, size = _plane_walk(nodes, n, updates, seed, compare_every, limit)
        rows += walk
        sizes.append(size)
    cpu = np.array([r[0] for r in rows])
    pairs = [(r[0], r[2]) for r in rows if not math.isnan(r[2])]
    ratios = [ts / c for c, ts in pairs]
    return {
        "nodes": nodes,
        "people": n,
        "seeds": list(seeds),
        "tree_size": int(np.median(sizes)),
        "cpu_median_s": float(np.median(cpu)),
        "cpu_p95_s": float(np.percentile(cpu, 95)),
        "with_path": int(sum(1 for r in rows if not math.isnan(r[1]))),
        "updates": len(rows),
        "length_median": float(np.nanmedian([r[1] for r in rows])),
        "rrtstar_time_median_s": float(np.median([p[1] for p in pairs])) if pairs else math.nan,
        "rrtstar_unreached": int(sum(1 for p in pairs if math.isinf(p[1]))),
        "comparisons": len(pairs),
        "ratio_median": float(np.median(ratios)) if ratios else math.nan,
        "limit_s": limit,
    }


def _plane_walk(
    nodes: int, n: int, updates: int, seed: int, compare_every: int, limit: float
) -> tuple[list[tuple[float, float, float]], int]:
    """Per update of one walk: (RRTX CPU s, path length or NaN without a path, OMPL RRT*'s
    CPU s to the same length or NaN when not compared); the tree's final size."""
    grid = HALL
    cfg = RRTXConfig(
        seed=seed,
        max_nodes=nodes,
        delta=1.5,
        samples_per_update=100,
        recompute_fraction=PLANE_RECOMPUTE,
    )
    rng = np.random.default_rng(seed)
    tree = RRTX(PlaneSpace(grid, ROBOT_RADIUS), GOAL, cfg, rng)
    tree.grow(4 * nodes)
    pose, t = np.array(START), 0.0
    people = crowd(n, seed, t)
    ids = [tree.add_obstacle(p, r) for p, r in zip(people.positions, people.radii)]
    tree.set_robot(pose)
    ompl_cfg = OMPLPlannerConfig(range=cfg.delta)
    rows = []
    for k in range(updates):
        path = np.vstack([pose, tree.X[tree.tree_path(tree.v_bot)]]) if tree.v_bot >= 0 else None
        t += 1.0 / cfg.replan_rate
        if path is not None:  # drive 0.2 s along the path at 0.55 m/s
            seg = np.hypot(*np.diff(path, axis=0).T)
            s = np.concatenate([[0.0], np.cumsum(seg)])
            step = min(0.55 / cfg.replan_rate, s[-1])
            pose = np.array([np.interp(step, s, path[:, 0]), np.interp(step, s, path[:, 1])])
        people = crowd(n, seed, t)
        c0 = time.process_time()
        tree.move_obstacles({oid: (p, r) for oid, p, r in zip(ids, people.positions, people.radii)})
        tree.set_robot(pose)
        tree.grow(cfg.samples_per_update)
        tree.set_robot(pose)
        cpu = time.process_time() - c0
        if tree.v_bot < 0:
            rows.append((cpu, math.nan, math.nan))
            continue
        states = np.vstack([pose, tree.X[tree.tree_path(tree.v_bot)]])
        length = float(np.sum(np.hypot(*np.diff(states, axis=0).T)))
        t_star = math.nan
        if k % compare_every == 0 and not _blocked_start(tree, pose, people):
            problem = Problem(
                rasterised(grid, people),
                tuple(pose),
                GOAL,
                robot_radius=ROBOT_RADIUS,
                seed=seed + k,
                time_limit=limit,
            )
            try:
                problem.check_endpoints()
                t_star = rrtstar_time_to(problem, length, ompl_cfg)
            except Exception:  # start inside a rasterised disc: no comparison this time
                t_star = math.nan
        rows.append((cpu, length, t_star))
    return rows, int(tree.n_alive - 1)


# ----------------------------------------------------------------- part 4
def kernel_run(nodes: int, n: int, seed: int, turn: float, repeats: int) -> dict:
    cfg = RRTXConfig(**{**RULES, "seed": seed, "max_nodes": nodes, "initial_samples": 4 * nodes})
    planner = RRTXReplanner(HALL, goal=GOAL, robot_radius=ROBOT_RADIUS, config=cfg)
    planner.update(np.array([*START, 0.0]), crowd(n, seed, 0.0, turn), 0.0)
    t = 1.0 / cfg.replan_rate
    pc = planner._people_cost(crowd(n, seed, t, turn), t)
    v, u, _ = planner.tree.graph_edges()
    keep = (v != ROOT) & (u != ROOT)  # the virtual root's edges cost 0 for ever
    A, B = planner.tree.X[v[keep]], planner.tree.X[u[keep]]
    times: dict[bool, list[float]] = {True: [], False: []}
    out = {}
    for _ in range(repeats):
        for fast in (True, False):
            c0 = time.process_time()
            out[fast] = pc._integrals(A, B, fast)
            times[fast].append(time.process_time() - c0)
    sp = planner.space
    dur = B[:, 2] - A[:, 2]
    cost = {
        f: dur + sp.prediction_weight * r[0] + sp.proxemic_weight * r[1] for f, r in out.items()
    }
    fast_s, plain_s = float(np.median(times[True])), float(np.median(times[False]))
    return {
        "nodes": nodes,
        "people": n,
        "turn": turn,
        "edges": len(A),
        "people_edges": int(np.count_nonzero(cost[False] > dur)),
        "fast_s": fast_s,
        "plain_s": plain_s,
        "speedup": plain_s / fast_s,
        "max_rel_cost_diff": float(np.max(np.abs(cost[True] - cost[False]) / cost[False])),
        "max_abs_pred_diff": float(np.max(np.abs(out[True][0] - out[False][0]))),
        "repeats": repeats,
    }


# ----------------------------------------------------------------- part 3
def static_quality(samples: list[int], seeds: int) -> list[dict]:
    out = []
    for walls in (False, True):
        grid = hall(walls)
        for m in samples:
            ratios, a, b = [], [], []
            for seed in range(seeds):
                problem = Problem(
                    grid, START, GOAL, robot_radius=ROBOT_RADIUS, max_iterations=m, seed=seed
                )
                rx = RRTXPlanner(RRTXConfig(delta=1.5, max_nodes=10 * m)).plan(problem)
                rs = RRTstarPlanner(OMPLPlannerConfig(range=1.5)).plan(problem)
                a.append(rx.cost.length)
                b.append(rs.cost.length)
                ratios.append(rx.cost.length / rs.cost.length)
            out.append(
                {
                    "map": grid.name,
                    "samples": m,
                    "seeds": seeds,
                    "rrtx_median": float(np.median(a)),
                    "rrtstar_median": float(np.median(b)),
                    "ratio_median": float(np.median(ratios)),
                    "ratio_max": float(np.max(ratios)),
                }
            )
    return out


def _fraction_or_none(text: str) -> float | None:
    """``--recompute-fraction``'s value: ``none``, or a number in [0, 1]."""
    if text == "none":
        return None
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"expected 'none' or a fraction in [0, 1], got {text!r}")
    return value


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--parts", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument(
        "--map", choices=["walls", "open"], default="walls", help="hall of parts 1 and 2"
    )
    parser.add_argument(
        "--rules",
        choices=["closed-loop", "fade"],
        default="closed-loop",
        help="part 1's settings: the navigator's RRTX_CLOSED_LOOP, or RRTXConfig defaults",
    )
    parser.add_argument(
        "--recompute-fraction",
        type=_fraction_or_none,
        default=RRTX_CLOSED_LOOP["recompute_fraction"],
        help="part 2's RRTXConfig.recompute_fraction ('none': node-by-node repair only)",
    )
    parser.add_argument(
        "--lazy-refresh",
        choices=["on", "off"],
        default="on",
        help="part 1 (closed-loop rules): RRTXConfig.lazy_refresh ('off': every edge costed)",
    )
    parser.add_argument("--nodes", type=int, nargs="+", default=[2000, 5000, 10000])
    parser.add_argument("--people", type=int, nargs="+", default=[10, 20])
    parser.add_argument("--updates", type=int, default=25)
    parser.add_argument(
        "--crowd",
        choices=["stay", "leave"],
        default="stay",
        help="people bounce off the hall's sides, or walk out of it (the v2-v7 figures)",
    )
    parser.add_argument("--turn", type=float, nargs="+", default=[0.0, 0.3])
    parser.add_argument("--scratch-runs", type=int, default=3)
    parser.add_argument("--scratch-limit", type=float, default=60.0)
    parser.add_argument("--compare-every", type=int, default=5)
    parser.add_argument("--rrtstar-limit", type=float, default=10.0)
    parser.add_argument("--kernel-repeats", type=int, default=5, help="part 4's timings")
    parser.add_argument("--samples", type=int, nargs="+", default=[1000, 3000])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--plane-seeds",
        type=int,
        default=1,
        help="part 2: walks per cell (seeds --seed, --seed + 1, ...), pooled",
    )
    parser.add_argument("--quick", action="store_true", help="2,000 nodes, 8 updates, 3 seeds")
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    if args.quick:
        args.nodes, args.updates, args.seeds, args.samples = [2000], 8, 3, [1000]
        args.scratch_runs, args.scratch_limit = 1, 20.0
    global HALL, RULES, PLANE_RECOMPUTE, STAY
    PLANE_RECOMPUTE = args.recompute_fraction
    STAY = args.crowd == "stay"
    HALL = hall(walls=args.map == "walls")
    # The fixed 60 s window of the v3-v6 figures: the closed-loop rules' horizon_slack
    # would widen it to 63.3 s on the walled hall (1.5 x 21.1 m at 0.5 m/s).
    RULES = {**RRTX_CLOSED_LOOP, "horizon_slack": None} if args.rules == "closed-loop" else {}
    if args.lazy_refresh == "off":
        RULES["lazy_refresh"] = False
    print(f"parts 1-2 on {HALL.name}, people who {args.crowd}; part 1 rules: {args.rules} {RULES}")
    warm_up()
    results: dict[str, list[dict]] = {}
    if 1 in args.parts:
        print("1. space-time replanning (CPU s per update; people cost refreshed or kept)")
        print(
            f"{'nodes':>6} {'people':>6} {'turn':>5} {'first s':>8} {'median s':>9} "
            f"{'p95 s':>7} {'refresh med':>11} {'refreshed':>9} {'costed/refr':>11} "
            f"{'deferred':>8} "
            f"{'repaired':>8} {'cost s':>7} {'scratch s':>9} {'unreached':>9} "
            f"{'x median':>8} {'x refresh':>9} valid"
        )
        rows = results.setdefault("space_time", [])
        for turn in args.turn:
            for nodes in args.nodes:
                for n in args.people:
                    r = space_time_run(
                        nodes, n, args.updates, args.seed, turn, args.scratch_runs,
                        args.scratch_limit,
                    )  # fmt: skip
                    rows.append(r)
                    print(
                        f"{r['nodes']:>6} {r['people']:>6} {r['turn']:>5.2f} "
                        f"{r['first_cpu_s']:>8.2f} {r['cpu_median_s']:>9.3f} "
                        f"{r['cpu_p95_s']:>7.3f} {r['refresh_cpu_median_s']:>11.3f} "
                        f"{100 * r['refreshed_fraction']:>8.0f}% {r['edges_per_refresh']:>11.0f} "
                        f"{r['deferred_per_refresh']:>8.0f} "
                        f"{r['repaired_median']:>8.0f} {r['cost_last']:>7.2f} "
                        f"{r['scratch_s_median']:>9.2f} "
                        f"{r['scratch_unreached']:>4}/{r['scratch_runs']:<4} "
                        f"{r['ratio_vs_median']:>7.0f}x {r['ratio_vs_refresh']:>8.0f}x "
                        f"{r['all_valid']}",
                        flush=True,
                    )
    if 2 in args.parts:
        print("\n2. (x, y) with people as moving discs: RRTX update vs OMPL RRT* from scratch")
        print(
            f"{'nodes':>6} {'people':>6} {'RRTX med ms':>11} {'p95 ms':>7} {'path':>7} "
            f"{'length m':>8} {'RRT* s to same':>14} {'unreached':>9} {'ratio (median)':>14}"
        )
        rows = results.setdefault("plane_vs_rrtstar", [])
        for nodes in args.nodes:
            for n in args.people:
                seeds = list(range(args.seed, args.seed + args.plane_seeds))
                r = plane_run(nodes, n, args.updates, seeds, args.compare_every, args.rrtstar_limit)
                rows.append(r)
                print(
                    f"{r['nodes']:>6} {r['people']:>6} {1e3 * r['cpu_median_s']:>11.2f} "
                    f"{1e3 * r['cpu_p95_s']:>7.2f} {r['with_path']:>3}/{r['updates']:<3} "
                    f"{r['length_median']:>8.3f} "
                    f"{r['rrtstar_time_median_s']:>14.3f} "
                    f"{r['rrtstar_unreached']:>4}/{r['comparisons']:<4} "
                    f"{r['ratio_median']:>13.1f}x",
                    flush=True,
                )
    if 4 in args.parts:
        print("\n4. people-cost kernel on every tree edge, shortcuts vs plain (CPU s, medians)")
        print(
            f"{'nodes':>6} {'people':>6} {'turn':>5} {'edges':>7} {'costed':>7} {'fast s':>7} "
            f"{'plain s':>7} {'speedup':>7} {'max rel cost diff':>17}"
        )
        rows = results.setdefault("kernel", [])
        for turn in args.turn:
            for nodes in args.nodes:
                for n in args.people:
                    r = kernel_run(nodes, n, args.seed, turn, args.kernel_repeats)
                    rows.append(r)
                    print(
                        f"{r['nodes']:>6} {r['people']:>6} {r['turn']:>5.2f} {r['edges']:>7} "
                        f"{r['people_edges']:>7} {r['fast_s']:>7.3f} {r['plain_s']:>7.3f} "
                        f"{r['speedup']:>6.2f}x {r['max_rel_cost_diff']:>17.1e}",
                        flush=True,
                    )
    if 3 in args.parts:
        print("\n3. static quality: path length at equal samples (median over seeds)")
        print(
            f"{'map':<22} {'samples':>7} {'RRTX m':>8} {'RRT* m':>8} {'ratio med':>9} "
            f"{'ratio max':>9}"
        )
        rows = static_quality(args.samples, args.seeds)
        results["static_quality"] = rows
        for r in rows:
            print(
                f"{r['map']:<22} {r['samples']:>7} {r['rrtx_median']:>8.3f} "
                f"{r['rrtstar_median']:>8.3f} {r['ratio_median']:>9.4f} {r['ratio_max']:>9.4f}",
                flush=True,
            )
    if args.json:
        results["meta"] = [
            {
                "argv": sys.argv[1:],
                "rules": args.rules,
                "crowd": args.crowd,
                "config": {k: repr(v) for k, v in RULES.items()},
            }
        ]
        atomic_write_bytes(args.json, json.dumps(results, indent=2).encode())


if __name__ == "__main__":
    main()
