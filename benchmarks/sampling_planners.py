"""Sampling planners through crowdplan: throughput side by side, and a resumable quality campaign.

Usage::

    python benchmarks/sampling_planners.py --out benchmarks/results/sampling_planners  # full
    python benchmarks/sampling_planners.py --quick --out /tmp/sp               # minutes
    python benchmarks/sampling_planners.py --out DIR --report                  # tables only
    python benchmarks/sampling_planners.py --out DIR --skip-speed --crowd-planners rrtstar
    python benchmarks/sampling_planners.py --out DIR --skip-speed --planners rrtstar-mp \
        lattice-astar --rerun                     # redo only these planners' rows

Every finished run is appended as one JSON line to ``DIR/rows.jsonl`` (flushed
and fsynced); a restart with the same ``--out`` and settings skips the rows it
finds, so an interrupted campaign resumes where it stopped. The summary
(``DIR/results.json``, written atomically) and the markdown tables are
rebuilt from all rows at the end, or alone with ``--report``. One process,
one planner at a time (the machine's cores are shared).

**Speed.** OMPL RRT* on ``forest_512`` (150 random discs on 512 x 512 cells
at 0.05 m, start and goal in opposite corners; like the map of the project's peer
measurements of OMPL, outside this repository) for 1 s, interleaved
rounds: the built-in ``PathLengthOptimizationObjective`` against the crowd
objective (a band of crowd cost), both through :mod:`crowdplan.planners.rrtstar`
(same Python validity lookup, same motion-checking resolution), in both
neighbour modes (radius, the default, and k-nearest, OMPL's default).
Reported: vertices per second and the ratio crowd / length per round.

**Quality (length objective).** Three real ROS maps (building_31 and
avz5floor_open at 0.05 m, willow at 0.1 m; robot radius 0.3 m) and three
MovingAI maps (den312d, arena, Berlin_1_256; 1 m cells, radius 0),
``--queries`` queries each. ROS queries: seeded random pairs of free lattice
points (cells whose indices are multiples of the 0.3 m lattice step, so that
the lattice planners need no snapping), at least 2 m apart, that A* connects;
MovingAI queries: evenly spaced lines of the upper three quarters of the
``.scen`` file. The reference is A* with line-of-sight shortcutting
(``AStarConfig(shortcut=True)``); for MovingAI its ratio to the ``.scen``
optimal (octile) length is printed as a check (any-angle is never longer).
Every planner gets one ``--budget`` second run per query (seed = query
index + 1), and its best cost at 0.1 / 0.5 / 1 / 5 s is read from
``stats.extra["cost_over_time"]`` of that run: for the OMPL planners as a
ratio to the reference length, for RRT*-MP as a ratio to lattice A*'s optimum
on the same primitive graph (its costs are seconds plus effort, not metres),
and for lattice A* (one-shot) 1.0 once its planning time has passed.
RRT*-MP and lattice A* need a primitive library that fits the map's
resolution: the shipped 0.05 m library on building_31 and avz5floor_open, a
0.1 m library (same model and 0.3 m lattice, built once into crowdplan's
cache) on willow. **MovingAI scaling**: MovingAI grids are unitless (the
``.scen`` lengths are in cells). The lattice planners read a MovingAI cell as
``MOVINGAI_CELL`` = 0.3 m, the lattice step, so every cell centre is a lattice
point (one cell per step; a 0.3 m-resolution library, same model and lattice,
built once into the cache): the same cells, obstacles and queries, with the
wheelchair's metric model (0.55 m/s, 0.2 m/s^2) on a map 0.3 times the
size in metres that a 1 m reading would give (den312d about 20 x 24 m,
Berlin_1_256 77 x 77 m). Radius 0 as for the other planners there (the
touched cells of a primitive must be free: a point robot that may not touch
an obstacle cell, corners included). Their paths are mapped back to cell
units before scoring, so the length column is cells against A*+LOS in
cells; the crowd layer is divided by 0.3 for them so that its integral per
cell is unchanged. The start heading is 0 (ignored by the geometric
planners), the goal heading free.
Lattice A* gets the same budget (its cost at t is "solved by t"); where it ran
out but RRT*-MP solved, an ``oracle`` stage reruns it with
``--oracle-seconds`` so RRT*-MP's ratio to the optimum exists there too.

**Independent collision check.** Every returned path is checked with shapely
(exact segment / closed-square intersection against the cells within the
robot radius of an obstacle by scipy's Euclidean distance transform), which
shares no code with crowdplan's checkers, as ``tests/oracles.py`` does; the
table counts the paths that fail.

**Kinodynamic truth.** Every RRT*-MP and lattice A* trajectory's controls
are re-integrated from its first state (the model's exact step,
``integrate_controls``) and compared with the lattice states it claims at
every joint (target 1e-6), with the control, speed and yaw-rate limits checked
(row fields ``kino_err``, ``kino_limits_ok``). ``--kino-seconds S`` adds a
stage ``kino`` that reruns the lattice planners on every query with an S s
budget, for rows stored before the check existed.

**Crowd cost on against off.** Per map a crowd-density layer is built as
``crowdplan plan --crowd random_destinations`` builds it (60 people walking
between random destinations for 40 s, counted by 5 m ceiling cameras,
converted to expected people met per metre, weight 5 m per person). The
crowd-on planners rerun every query with that layer as ``Problem.cost``
(lattice planners with ``cost_field_weight = 1 / v_max``, so one metre of crowd
cost weighs as much as one metre driven at top speed); their paths are
compared with the same planner's length-only path of the quality stage (same
query, seed and budget). Both paths are scored by the same exact traversal
of the layer: people met (crowd integral / weight) and length. Reported per
map: total people met by the length-only and the crowd-on paths, the share
avoided, and the extra length paid, over the queries both solved.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import shapely
from scipy import ndimage

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from crowdplan.core import PlanningError  # noqa: E402
from crowdplan.fileio import write_json  # noqa: E402
from crowdplan.maps.grid import OccupancyGrid  # noqa: E402
from crowdplan.maps.movingai import load_movingai_map, load_movingai_scenarios  # noqa: E402
from crowdplan.maps.ros import load_ros_map  # noqa: E402
from crowdplan.planners import rrtstar  # noqa: E402, F401 - registers the planners
from crowdplan.planners.astar import AStar, AStarConfig  # noqa: E402
from crowdplan.planners.base import Problem, make_planner  # noqa: E402
from crowdplan.planners.rrtstar import path_cost  # noqa: E402

OMPL_PLANNERS = ["rrtstar", "informed-rrtstar", "bitstar", "prmstar", "fmt"]
LATTICE_PLANNERS = ["rrtstar-mp", "lattice-astar"]
PLANNERS = OMPL_PLANNERS + LATTICE_PLANNERS
CROWD_PLANNERS = [p for p in PLANNERS if p != "prmstar"]  # prmstar refuses a cost layer
ROS_MAPS = [
    ("building_31.yaml", 0.3),
    ("avz5floor_open.yaml", 0.3),
    ("willow-2010-02-18-0.10.yaml", 0.3),
]
MOVINGAI_MAPS = ["den312d.map", "arena.map", "Berlin_1_256.map"]
TIMES = (0.1, 0.5, 1.0, 5.0)
LATTICE_SPACING = 0.3
CROWD_WEIGHT = 5.0  # metres per expected person met, the CLI's default
V_MAX = 0.55
FIRST_SOLUTION_BUDGET = 1_500_000  # RRT*-MP iterations per --first-solution run
MOVINGAI_CELL = 0.3  # metres a MovingAI cell is read as by the lattice planners (see above)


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


# -------------------------------------------------------- collision oracle
class IndependentCheck:
    """Exact segment/closed-cell test with shapely and scipy; no crowdplan checker code.

    The same rule as ``tests/oracles.py::path_is_collision_free`` (a cell is
    blocked when its centre is within the radius of an obstacle or unknown
    cell centre, or of the ring outside the map), with the STRtree built once
    per map instead of once per path.
    """

    def __init__(self, grid: OccupancyGrid, radius: float) -> None:
        obstacle = (grid.data >= grid.lethal_threshold) | (grid.data < 0)
        padded = np.pad(~obstacle, 1, constant_values=False)
        dist = ndimage.distance_transform_edt(padded)[1:-1, 1:-1] * grid.resolution
        iy, ix = np.nonzero(dist <= radius + 1e-9)
        self.grid = grid
        self.tree = shapely.STRtree(shapely.box(ix, iy, ix + 1, iy + 1)) if len(ix) else None

    def free(self, positions: np.ndarray) -> bool:
        uv = self.grid.world_to_grid(np.asarray(positions, float).reshape(-1, 2))
        if not np.all((uv >= 0) & (uv <= [self.grid.width, self.grid.height])):
            return False
        if self.tree is None:
            return True
        if len(uv) == 1:
            geoms = [shapely.Point(uv[0])]
        else:
            geoms = shapely.linestrings(np.stack([uv[:-1], uv[1:]], axis=1))
        return self.tree.query(geoms, predicate="intersects").size == 0


def kinodynamic_check(result) -> tuple[float, bool]:
    """Re-integrate a lattice planner's controls from its first state (the model's exact step).

    Returns the largest error at the primitive joints against the lattice
    states the result claims (position m, yaw rad, speed, yaw rate; max over
    components) and whether every control and every knot's speed and yaw rate
    is within the model's limits.
    """
    from crowdplan.planners.primitives import LIMIT_TOLERANCE, default_library, integrate_controls

    model = default_library().config.model  # every library of the campaign has this model
    states, controls = result.stats.extra["states"], result.stats.extra["controls"]
    s = np.array([states[0, 0], states[0, 1], states[0, 2], states[0, 3], 0.0])
    t, joint, err, ok = 0.0, 1, 0.0, True
    for _, dt, a, alpha in controls:
        ok &= abs(a) <= model.a_max and abs(alpha) <= model.alpha_max
        s = integrate_controls(s, [[a, alpha]], dt)[-1]
        t += dt
        ok &= model.v_min - LIMIT_TOLERANCE <= s[3] <= model.v_max + LIMIT_TOLERANCE
        ok &= abs(s[4]) <= model.omega_max + LIMIT_TOLERANCE
        if joint < len(states) and abs(t - states[joint, 5]) < 1e-9:
            want = states[joint]
            yaw = abs((s[2] - want[2] + np.pi) % (2 * np.pi) - np.pi)
            err = max(err, *np.abs(s[:2] - want[:2]), yaw, abs(s[3] - want[3]), abs(s[4]))
            joint += 1
    if joint != len(states):  # a joint the controls never reach
        err = math.inf
    return float(err), bool(ok)


# ---------------------------------------------------------------- queries
class MapCase:
    """One map of the campaign: grid, radius, queries, reference paths and crowd layer."""

    def __init__(self, name: str, kind: str, grid: OccupancyGrid, radius: float) -> None:
        self.name, self.kind, self.grid, self.radius = name, kind, grid, radius
        self.pairs: list[np.ndarray] = []
        self.refs: list[float] = []
        self.scen_optimal: list[float | None] = []
        self.field: np.ndarray | None = None
        self.check = IndependentCheck(grid, radius)
        self.library: str | None = None
        self.lattice = True  # RRT*-MP and lattice A* run here
        # the grid the lattice planners see (the same cells, maybe another cell size)
        self.lattice_grid = grid

    def to_lattice(self, xy: np.ndarray) -> np.ndarray:
        """Points of the map in the lattice planners' grid."""
        if self.lattice_grid is self.grid:
            return np.asarray(xy, float).reshape(-1, 2)
        uv = self.grid.world_to_grid(np.asarray(xy, float).reshape(-1, 2))
        return self.lattice_grid.grid_to_world(uv)

    def from_lattice(self, xy: np.ndarray) -> np.ndarray:
        """Points of the lattice planners' grid in the map."""
        if self.lattice_grid is self.grid:
            return np.asarray(xy, float).reshape(-1, 2)
        uv = self.lattice_grid.world_to_grid(np.asarray(xy, float).reshape(-1, 2))
        return self.grid.grid_to_world(uv)

    @property
    def lattice_scale(self) -> float:
        """Metres of the lattice grid per map unit."""
        return self.lattice_grid.resolution / self.grid.resolution


def _reference(grid: OccupancyGrid, radius: float, pair: np.ndarray) -> float | None:
    try:
        problem = Problem(grid, pair[0], pair[1], radius)
        return AStar(AStarConfig(shortcut=True)).plan(problem).length
    except PlanningError:
        return None


def build_cases(n: int, cache: Path) -> list[MapCase]:
    """The six maps with ``n`` solvable queries each (deterministic), crowd layers cached."""
    data = ROOT / "tests" / "data"
    cases = []
    rng = np.random.default_rng(0)
    for name, radius in ROS_MAPS:
        grid = load_ros_map(data / "rosmaps" / name)
        case = MapCase(name.split(".yaml")[0], "ros", grid, radius)
        step = round(LATTICE_SPACING / grid.resolution)
        free = np.argwhere(~grid.inflated_mask(radius))
        free = free[(free[:, 0] % step == 0) & (free[:, 1] % step == 0)]
        tries = 0
        while len(case.pairs) < n and tries < 50 * n:
            tries += 1
            cells = free[rng.choice(len(free), 2, replace=False)][:, ::-1]
            pair = grid.cell_to_world(cells)
            if np.hypot(*(pair[1] - pair[0])) < 2.0:
                continue
            ref = _reference(grid, radius, pair)
            if ref is not None:
                case.pairs.append(pair)
                case.refs.append(ref)
                case.scen_optimal.append(None)
        if abs(grid.resolution - 0.05) > 1e-9:
            case.library = str(_library_for(grid.resolution))
        cases.append(case)
    for name in MOVINGAI_MAPS:
        grid = load_movingai_map(data / "movingai" / name)
        scen = load_movingai_scenarios(data / "movingai" / f"{name}.scen")
        case = MapCase(name.split(".map")[0], "movingai", grid, 0.0)
        case.lattice_grid = OccupancyGrid(
            grid.data, MOVINGAI_CELL, origin=(0.0, 0.0, 0.0), name=f"{grid.name} (0.3 m cells)"
        )
        case.library = str(_library_for(MOVINGAI_CELL))
        for i in np.linspace(len(scen) // 4, len(scen) - 1, 2 * n).astype(int):
            if len(case.pairs) == n:
                break
            pair = np.array([scen[i].start_xy, scen[i].goal_xy])
            ref = _reference(grid, 0.0, pair)
            if ref is not None:
                case.pairs.append(pair)
                case.refs.append(ref)
                case.scen_optimal.append(scen[i].optimal_length)
        cases.append(case)
    for case in cases:
        case.field = _crowd_field(case, cache)
    return cases


def _library_for(resolution: float) -> Path:
    """The default model and lattice at another map resolution, built once into the cache."""
    from crowdplan.planners.primitives import LibraryConfig, cache_path, cached_library

    default = LibraryConfig()
    config = replace(default, lattice=replace(default.lattice, resolution=resolution))
    cached_library(config, progress=True)
    return cache_path(config)


def _crowd_field(case: MapCase, cache: Path) -> np.ndarray:
    """The CLI's ``--crowd random_destinations`` layer (per metre, weight 5), cached as .npy."""
    path = cache / f"crowd_{case.name}.npy"
    if path.is_file():
        return np.load(path)
    from crowdplan.costmaps import PlanningCost
    from crowdplan.costmaps.crowd_layer import CrowdLayerConfig, crowd_layer, simulated_density

    density = simulated_density(case.grid, CrowdLayerConfig(people=60, seconds=40.0, seed=0))
    layer = crowd_layer(density.probabilities(), case.grid, case.radius, CROWD_WEIGHT)
    field = PlanningCost(case.grid, [layer]).per_metre()
    tmp = path.with_suffix(".tmp.npy")
    np.save(tmp, field)
    tmp.replace(path)
    return field


# ------------------------------------------------------------------- runs
def cost_at(history: list, t: float) -> float:
    """Best cost recorded at or before ``t`` seconds (inf before the first solution)."""
    best = math.inf
    for when, c in history:
        if when <= t:
            best = c
    return best


def run_one(case: MapCase, planner: str, q: int, budget: float, stage: str) -> dict:
    """One run: the row to store (JSON-ready; inf written as None)."""
    crowd_on = stage == "crowd"
    pair = case.pairs[q]
    start = (*pair[0], 0.0)
    problem = Problem(case.grid, start, pair[1], case.radius, cost=case.field if crowd_on else None,
                      time_limit=budget, seed=q + 1)  # fmt: skip
    options = {}
    lattice = planner in LATTICE_PLANNERS
    if lattice:
        options = {"library": case.library, "cost_field_weight": 1.0 / V_MAX}
        s, g = case.to_lattice(pair)
        field = case.field / case.lattice_scale if crowd_on else None
        problem = replace(problem, grid=case.lattice_grid, start=(*s, 0.0), goal=g, cost=field)
    row = {"stage": stage, "map": case.name, "planner": planner,
           "query": q, "ref": case.refs[q]}  # fmt: skip
    t0, cpu0 = time.perf_counter(), time.process_time()
    # The cores are shared: record what this run actually got (CPU seconds of the
    # process over the run, and the machine's 1-minute load average after it).
    try:
        res = make_planner(planner, **options).plan(problem)
    except PlanningError as e:
        row.update(ok=False, error=type(e).__name__, time_s=time.perf_counter() - t0,
                   cpu_s=time.process_time() - cpu0, load=os.getloadavg()[0])  # fmt: skip
        return row
    row.update(cpu_s=time.process_time() - cpu0, load=os.getloadavg()[0])
    if lattice:
        row["kino_err"], row["kino_limits_ok"] = kinodynamic_check(res)
    scored = Problem(case.grid, pair[0], pair[1], case.radius, cost=case.field)
    positions = case.from_lattice(res.positions) if lattice else res.positions
    length, crowd = path_cost(scored, positions)
    if planner == "lattice-astar":
        history = [(res.stats.time_s, res.cost.total)]
    else:
        history = res.stats.extra["cost_over_time"]
    row.update(
        ok=True,
        time_s=res.stats.time_s,
        free=bool(case.check.free(positions)),
        length=length,
        people_met=crowd / CROWD_WEIGHT,
        cost=res.cost.total,
        ratio=length / case.refs[q],
        repaired=int(res.stats.extra.get("repaired_segments", 0)),
        tree_size=res.stats.tree_size,
        iterations=res.stats.iterations,
        **{f"c{t:g}": _finite_or_none(cost_at(history, t)) for t in TIMES},
    )
    return row


def _finite_or_none(x: float) -> float | None:
    return x if math.isfinite(x) else None


def _key(row: dict) -> tuple:
    return row["stage"], row["map"], row["planner"], row["query"]


def load_rows(path: Path) -> list[dict]:
    if not path.is_file():
        return []
    rows = []
    for line in path.read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:  # a line cut by an interruption
            continue
    return rows


def drop_rows(path: Path, planners: set[str]) -> None:
    """Rewrite ``path`` (atomically) without the rows of ``planners``."""
    keep = [r for r in load_rows(path) if r["planner"] not in planners]
    tmp = path.with_suffix(".tmp")
    tmp.write_text("".join(json.dumps(r) + "\n" for r in keep))
    tmp.replace(path)


def campaign(
    cases: list[MapCase],
    rows_path: Path,
    budget: float,
    stages: list[tuple[str, list[str]]],
    oracle_seconds: float,
    kino_seconds: float = 0.0,
) -> None:
    """Run every missing (stage, map, planner, query), appending each row as it finishes.

    Queries are the outer loop, so an interrupted stage has covered every map
    about equally. Stage ``oracle`` reruns lattice A* with ``oracle_seconds``
    where it ran out of budget in the length stage but RRT*-MP solved, so
    RRT*-MP's cost can be compared with the lattice optimum there too.
    """
    if rows_path.is_file() and not rows_path.read_bytes().endswith(b"\n"):
        with rows_path.open("a") as f:  # an interrupted write: end its line
            f.write("\n")
    n = max(len(c.pairs) for c in cases)
    for stage, planners in stages:
        rows = {_key(r): r for r in load_rows(rows_path)}
        todo = []
        for q in range(n):
            for case in cases:
                for planner in planners:
                    if q >= len(case.pairs) or (planner in LATTICE_PLANNERS and not case.lattice):
                        continue
                    if (stage, case.name, planner, q) in rows:
                        continue
                    if stage == "oracle":
                        mp = rows.get(("length", case.name, "rrtstar-mp", q))
                        la = rows.get(("length", case.name, "lattice-astar", q))
                        if not (mp and mp["ok"] and la and not la["ok"]):
                            continue
                    todo.append((case, planner, q))
        seconds = {"oracle": oracle_seconds, "kino": kino_seconds}.get(stage, budget)
        print(f"stage {stage}: {len(todo)} runs to do, at most {len(todo) * seconds / 60:.0f} min",
              file=sys.stderr, flush=True)  # fmt: skip
        with rows_path.open("a") as f:
            for k, (case, planner, q) in enumerate(todo):
                row = run_one(case, planner, q, seconds, stage)
                f.write(json.dumps(row) + "\n")
                f.flush()
                os.fsync(f.fileno())
                status = f"{row['ratio']:.3f}" if row["ok"] else row["error"]
                print(f"[{k + 1}/{len(todo)}] {stage} {case.name} {planner} q{q}: {status}",
                      file=sys.stderr, flush=True)  # fmt: skip


# ----------------------------------------------------------------- tables
def _med(xs: list[float]) -> str:
    return f"{np.median(xs):.3f}" if xs else "-"


def _lattice_optimum(rows: list[dict]) -> dict[tuple, float]:
    """Lattice A*'s optimum per (map, query): its length-stage run, else its oracle run."""
    out = {}
    for stage in ("oracle", "length"):  # the length stage's own run wins
        for r in rows:
            if r["stage"] == stage and r["planner"] == "lattice-astar" and r["ok"]:
                out[("length", r["map"], r["query"])] = r["cost"]
    return out


def quality_table(rows: list[dict], cases: list[MapCase]) -> str:
    sel_rows = [r for r in rows if r["stage"] == "length"]
    optimum = _lattice_optimum(rows)
    head = "| map | planner | solved | independent check fails | length / A*+LOS (median) | "
    head += " | ".join(f"cost@{t:g}s (solved)" for t in TIMES)
    head += " | repaired paths | failures | CPU s per run (median) |"
    out = [head, "|---|---|---:|---:|---:|" + "---:|" * len(TIMES) + "---:|---|---:|"]
    for case in cases:
        for p in PLANNERS:
            sel = [r for r in sel_rows if r["map"] == case.name and r["planner"] == p]
            if not sel:
                continue
            ok = [r for r in sel if r["ok"]]
            cells = []
            for t in TIMES:
                if p in LATTICE_PLANNERS:  # own objective, against the lattice optimum
                    vals = [
                        r[f"c{t:g}"] / optimum[("length", r["map"], r["query"])]
                        for r in ok
                        if r[f"c{t:g}"] is not None and ("length", r["map"], r["query"]) in optimum
                    ]
                else:
                    vals = [r[f"c{t:g}"] / r["ref"] for r in ok if r[f"c{t:g}"] is not None]
                cells.append(f"{_med(vals)} ({len(vals)})")
            out.append(
                f"| {case.name} | {p} | {len(ok)}/{len(sel)} | "
                f"{sum(not r['free'] for r in ok)} | {_med([r['ratio'] for r in ok])} | "
                + " | ".join(cells)
                + f" | {sum(r['repaired'] > 0 for r in ok)} | {_failures(sel)} | "
                + _med([r["cpu_s"] for r in sel if "cpu_s" in r])
                + " |"
            )
    return "\n".join(out)


def kino_table(rows: list[dict], cases: list[MapCase]) -> str:
    """Re-integration error and limits of every lattice-planner trajectory that has them."""
    out = ["| map | planner | stages | trajectories checked | max re-integration error at "
           "joints | limit violations |", "|---|---|---|---:|---:|---:|"]  # fmt: skip
    for case in cases:
        for p in LATTICE_PLANNERS:
            sel = [r for r in rows if r["ok"] and r["map"] == case.name and r["planner"] == p
                   and "kino_err" in r]  # fmt: skip
            if sel:
                worst = max(r["kino_err"] for r in sel)
                bad = sum(not r["kino_limits_ok"] for r in sel)
                stages = ", ".join(sorted({r["stage"] for r in sel}))
                out.append(f"| {case.name} | {p} | {stages} | {len(sel)} | {worst:.1e} | {bad} |")
    return "\n".join(out)


def _failures(rows: list[dict]) -> str:
    """Failed runs by error: T timed out (budget), N no valid path, other names in full."""
    short = {"PlannerTimedOut": "T", "NoValidPathFound": "N"}
    counts: dict[str, int] = {}
    for r in rows:
        if not r["ok"]:
            name = short.get(r["error"], r["error"])
            counts[name] = counts.get(name, 0) + 1
    return " ".join(f"{k}:{v}" for k, v in sorted(counts.items())) or "-"


def reference_table(cases: list[MapCase]) -> str:
    out = ["| map | queries | reference length m (median) | A*+LOS / .scen octile optimum "
           "(median [min, max]) |", "|---|---:|---:|---:|"]  # fmt: skip
    for c in cases:
        scen = [r / o for r, o in zip(c.refs, c.scen_optimal) if o]
        check = f"{_med(scen)} [{min(scen):.3f}, {max(scen):.3f}]" if scen else "-"
        out.append(f"| {c.name} | {len(c.pairs)} | {_med(c.refs)} | {check} |")
    return "\n".join(out)


def crowd_pairs(rows: list[dict]) -> list[tuple[dict, dict]]:
    """(length-only row, crowd-on row) of the same map, planner and query, both solved."""
    by_key = {_key(r): r for r in rows}
    out = []
    for r in rows:
        if r["stage"] == "crowd" and r["ok"]:
            base = by_key.get(("length", r["map"], r["planner"], r["query"]))
            if base is not None and base["ok"]:
                out.append((base, r))
    return out


def crowd_table(rows: list[dict], cases: list[MapCase]) -> str:
    pairs = crowd_pairs(rows)
    out = ["| map | planner | queries (both solved / crowd-on run) | people met, length-only | "
           "people met, crowd-on | crowd avoided (total) | length paid (total) | "
           "avoided / paid per query (median) | crowd-on check fails |",
           "|---|---|---:|---:|---:|---:|---:|---:|---:|"]  # fmt: skip
    for case in cases:
        for p in PLANNERS:
            runs = [r for r in rows if r["stage"] == "crowd" and r["map"] == case.name
                    and r["planner"] == p]  # fmt: skip
            if not runs:
                continue
            sel = [(b, c) for b, c in pairs if b["map"] == case.name and b["planner"] == p]
            if not sel:
                out.append(f"| {case.name} | {p} | 0/{len(runs)} |" + " - |" * 6)
                continue
            ml = sum(b["people_met"] for b, _ in sel)
            mc = sum(c["people_met"] for _, c in sel)
            ll = sum(b["length"] for b, _ in sel)
            lc = sum(c["length"] for _, c in sel)
            avoided = f"{100 * (1 - mc / ml):.0f} %" if ml > 0 else "-"
            per_avoided = [1 - c["people_met"] / b["people_met"] for b, c in sel
                           if b["people_met"] > 0]  # fmt: skip
            per_paid = [c["length"] / b["length"] - 1 for b, c in sel]
            per = f"{100 * np.median(per_avoided):.0f} % / " if per_avoided else "- / "
            per += f"{100 * np.median(per_paid):+.1f} %"
            fails = sum(not c["free"] for _, c in sel)
            out.append(f"| {case.name} | {p} | {len(sel)}/{len(runs)} | {ml:.2f} | {mc:.2f} | "
                       f"{avoided} | {100 * (lc / ll - 1):+.1f} % | {per} | {fails} |")  # fmt: skip
    return "\n".join(out)


FIRST_SOLUTION_MAPS = ["building_31", "willow-2010-02-18-0.10", "Berlin_1_256"]
FIRST_SOLUTION_VARIANTS = {
    "default": {},
    "no steering": {"steer_bias": 0.0},
    "unbiased": {"steer_bias": 0.0, "path_bias": 0.0},
}


def first_solution(cases: list[MapCase], n: int, max_iterations: int) -> list[dict]:
    """RRT*-MP iterations to the first solution on each map's ``n`` longest queries.

    An iteration budget instead of a clock, so that the figures do not
    depend on the load of the shared cores; the seconds are reported beside.
    """
    from crowdplan.planners.rrtstar_mp import RRTStarMP, RRTStarMPConfig

    rows = []
    for case in cases:
        if case.name not in FIRST_SOLUTION_MAPS:
            continue
        for q in np.argsort(case.refs)[::-1][:n].tolist():
            s, g = case.to_lattice(case.pairs[q])
            problem = Problem(case.lattice_grid, (*s, 0.0), g, case.radius,
                              max_iterations=max_iterations, seed=q + 1)  # fmt: skip
            for name, fields in FIRST_SOLUTION_VARIANTS.items():
                cfg = RRTStarMPConfig(library=case.library, cost_field_weight=1.0 / V_MAX, **fields)
                row = {"map": case.name, "query": q, "ref": case.refs[q], "variant": name}
                try:
                    hist = RRTStarMP(cfg).plan(problem).stats.extra["history"]
                    row.update(iterations=int(hist[0, 1]), seconds=float(hist[0, 0]))
                except PlanningError:
                    row.update(iterations=None, seconds=None)
                rows.append(row)
                print(f"first solution {case.name} q{q} {name}: {row['iterations']}",
                      file=sys.stderr, flush=True)  # fmt: skip
    return rows


def first_solution_table(rows: list[dict], max_iterations: int) -> str:
    out = ["| map | variant | queries | solved within the budget | iterations to the first "
           "solution (median [min, max]) | seconds (median) |",
           "|---|---|---:|---:|---:|---:|"]  # fmt: skip
    for m in FIRST_SOLUTION_MAPS:
        for name in FIRST_SOLUTION_VARIANTS:
            sel = [r for r in rows if r["map"] == m and r["variant"] == name]
            if not sel:
                continue
            its = [r["iterations"] if r["iterations"] is not None else math.inf for r in sel]
            secs = [r["seconds"] for r in sel if r["seconds"] is not None]
            solved = sum(r["iterations"] is not None for r in sel)
            out.append(f"| {m} | {name} | {len(sel)} | {solved} | {np.median(its):.0f} "
                       f"[{min(its):.0f}, {max(its):.0f}] | {_med(secs)} |")  # fmt: skip
    return "\n".join(out) + f"\n\nBudget: {max_iterations} iterations per run."


CONVERGENCE_FILES = [
    # (label, file under benchmarks/results, written by benchmarks/rrtstar_mp.py --json)
    ("station, before (Python loop)", "rrtstar_mp_variants.json"),
    ("station", "sampling_planners/convergence_station.json"),
    ("detours, before (Python loop)", "rrtstar_mp_variants_detours.json"),
    ("detours", "sampling_planners/convergence_detours.json"),
]


def convergence_table() -> str:
    """RRT*-MP / lattice A* optimum on the station queries of benchmarks/rrtstar_mp.py."""
    out = ["| query set | variant | config | queries | median ratio 1 s / 5 s / 10 s | "
           "solved by 1 s / 5 s / 10 s | iterations/s (median) |",
           "|---|---|---|---:|---:|---:|---:|"]  # fmt: skip
    for label, name in CONVERGENCE_FILES:
        path = ROOT / "benchmarks" / "results" / name
        if not path.is_file():
            continue
        conv = json.loads(path.read_text())["convergence"]
        for variant, entry in conv["variants"].items():
            ratios = [{k: math.inf if v is None else v for k, v in q["variants"][variant]
                       ["ratios"].items()} for q in conv["queries"]]  # fmt: skip  # null: unsolved
            keys = list(ratios[0])
            med = " / ".join(f"{np.median([r[k] for r in ratios]):.3f}" for k in keys)
            solved = " / ".join(str(sum(math.isfinite(r[k]) for r in ratios)) for k in keys)
            out.append(f"| {label} | {variant} | {json.dumps(entry['config'])} | {len(ratios)} | "
                       f"{med} | {solved} | {entry['median_iterations_per_s']:.0f} |")  # fmt: skip
    return "\n".join(out)


def summary(rows: list[dict]) -> dict:
    """Per (stage, map, planner) medians, for the results file."""
    out: dict = {}
    for stage, m, p in sorted({(r["stage"], r["map"], r["planner"]) for r in rows}):
        sel = [r for r in rows if (r["stage"], r["map"], r["planner"]) == (stage, m, p)]
        ok = [r for r in sel if r["ok"]]
        out[f"{stage}/{m}/{p}"] = {
            "runs": len(sel),
            "solved": len(ok),
            "independent_check_fails": sum(not r["free"] for r in ok),
            "median_length_ratio": float(np.median([r["ratio"] for r in ok])) if ok else None,
            "median_people_met": float(np.median([r["people_met"] for r in ok])) if ok else None,
        }
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="directory for rows and results")
    parser.add_argument("--quick", action="store_true", help="3 queries, 1 s budgets, 2 rounds")
    parser.add_argument("--queries", type=int, default=None, help="queries per map (default 20)")
    parser.add_argument("--budget", type=float, default=None, help="seconds per run (default 5)")
    parser.add_argument("--skip-speed", action="store_true", help="no throughput section")
    parser.add_argument("--report", action="store_true", help="only print tables from the rows")
    parser.add_argument("--no-crowd", action="store_true", help="skip the crowd-on stage")
    parser.add_argument("--oracle-seconds", type=float, default=60.0,
                        help="lattice A* budget of the oracle stage; 0 skips it")  # fmt: skip
    parser.add_argument("--crowd-planners", nargs="+", default=CROWD_PLANNERS,
                        choices=[p for p in PLANNERS if p != "prmstar"],
                        help="planners of the crowd-on stage (default %(default)s)")  # fmt: skip
    parser.add_argument("--planners", nargs="+", default=PLANNERS, choices=PLANNERS,
                        help="run only these planners (all stages; default all)")  # fmt: skip
    parser.add_argument("--kino-seconds", type=float, default=0.0,
                        help="extra stage: lattice planners rerun with this budget for the "
                        "re-integration check, for rows stored before it existed")  # fmt: skip
    parser.add_argument("--first-solution", type=int, default=0, metavar="N",
                        help="RRT*-MP iterations to a first solution on the N longest queries "
                        "of three maps, per sampling variant (stored in results.json)")  # fmt: skip
    parser.add_argument("--rerun", action="store_true",
                        help="drop the rows of --planners first (rerun them)")  # fmt: skip
    args = parser.parse_args(argv)
    n = args.queries or (3 if args.quick else 20)
    budget = args.budget or (1.0 if args.quick else 5.0)
    args.out.mkdir(parents=True, exist_ok=True)
    rows_path = args.out / "rows.jsonl"
    results_path = args.out / "results.json"
    results = json.loads(results_path.read_text()) if results_path.is_file() else {}
    if not args.skip_speed and not args.report:
        results["speed"] = speed(rounds=2 if args.quick else 5, seconds=1.0)
        write_json(results_path, results)
    if "speed" in results:
        print("## RRT* throughput, crowd objective vs length objective (1 s, forest_512)\n")
        print(speed_table(results["speed"]) + "\n", flush=True)
    t0 = time.perf_counter()
    cases = build_cases(n, args.out)
    print(f"queries and crowd layers: {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    if args.first_solution > 0 and not args.report:
        results["first_solution"] = {
            "max_iterations": FIRST_SOLUTION_BUDGET,
            "rows": first_solution(cases, args.first_solution, FIRST_SOLUTION_BUDGET),
        }
        write_json(results_path, results)
    if not args.report:
        if args.rerun:
            drop_rows(rows_path, set(args.planners))
        chosen = [p for p in PLANNERS if p in args.planners]
        stages = [("length", chosen)]
        if not args.no_crowd:
            stages.append(("crowd", [p for p in args.crowd_planners if p in chosen]))
        if args.oracle_seconds > 0 and "lattice-astar" in chosen:
            stages.append(("oracle", ["lattice-astar"]))
        if args.kino_seconds > 0:
            stages.append(("kino", [p for p in LATTICE_PLANNERS if p in chosen]))
        campaign(cases, rows_path, budget, stages, args.oracle_seconds, args.kino_seconds)
    rows = load_rows(rows_path)
    results.update(
        settings={
            "queries_per_map": n,
            "budget_s": budget,
            "crowd_weight": CROWD_WEIGHT,
            "command": " ".join(sys.argv),
        },
        summary=summary(rows),
        rows=rows,
    )
    write_json(results_path, results)
    print("## Queries and the any-angle reference\n")
    print(reference_table(cases) + "\n")
    print(f"## Quality, length objective ({n} queries per map, one {budget:g} s run each)\n")
    print("cost@t: OMPL planners best cost / A*+LOS length; RRT*-MP and lattice A* their cost "
          "(time + effort) / lattice A*'s optimum. (n) = queries solved by t. OMPL costs are "
          "the planner's own, before the exact-check repair; the length column is the "
          "returned (repaired) path. Failures: T timed out, N no valid path. CPU s: what the "
          "process got during the run (shared cores). MovingAI maps: RRT*-MP and lattice A* "
          "read a cell as 0.3 m, the lattice step (a 0.3 m library; see the script's "
          "docstring); their paths are mapped back to cells, so their length column is cells "
          "against A*+LOS in cells like the other planners'.\n")  # fmt: skip
    print(quality_table(rows, cases) + "\n", flush=True)
    print(f"## Crowd cost on vs off ({budget:g} s per run, people met by the layer)\n")
    print(crowd_table(rows, cases) + "\n")
    if "first_solution" in results:
        fs = results["first_solution"]
        print("## RRT*-MP first solution on long queries (sampling variants)\n")
        print(
            "The longest queries (by A*+LOS length) of three maps, one run per variant with "
            "the same seed, RRT*-MP length-only (crowd weight as above): iterations until the "
            "first path to the goal; default = path_bias 0.3, steer_bias 0.5 (path_bias acts "
            "only once a path exists: 'no steering' and 'unbiased' coincide here).\n"
        )
        print(first_solution_table(fs["rows"], fs["max_iterations"]) + "\n")
    print("## Kinodynamic truth (RRT*-MP and lattice A*, every row that carries the check)\n")
    print("Each trajectory's controls re-integrated from its first state with the model's exact "
          "step (`integrate_controls`), compared with the lattice states it claims at every "
          "primitive joint (position m, yaw rad, speed m/s, yaw rate; target 1e-6), and the "
          "acceleration, speed and yaw-rate limits checked at every knot.\n")  # fmt: skip
    print(kino_table(rows, cases) + "\n")
    print("## RRT*-MP convergence to the lattice A* optimum (benchmarks/rrtstar_mp.py)\n")
    print("Station map (0.05 m), radius 0.35 m, 5-12 m queries, 10 s per run, same queries and "
          "seeds for every variant of a set (interleaved). Ratio: RRT*-MP's best cost / lattice "
          "A*'s optimum at that time (inf if unsolved; the median counts it). Detours: "
          "optimum arc length >= 1.2 x straight distance (--detours-only --queries 6 --seed 2). "
          "'before' rows: the committed runs of the former Python iteration loop (defaults "
          "then: path_bias 0, no steering).\n")  # fmt: skip
    print(convergence_table() + "\n")


if __name__ == "__main__":
    main()
