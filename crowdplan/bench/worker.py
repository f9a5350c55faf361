"""One benchmark run: :func:`execute_run` turns a :class:`RunSpec` into a JSON-ready record.

This is the function every executor ships to its workers (a process pool, a
Dask cluster or the calling process), so it takes and returns plain data.
Maps and crowd layers are cached per worker process (a crowd layer simulates a
crowd once per worker; the simulation is seeded, so every worker builds the
same layer).

* **crowdplan planners** (``astar``, ``rrtstar``, ...) are logged as
  ``crowdplan_<label>``; their OMPL adapters optimise the crowd objective;
* **unmodified OMPL planners** (``ompl:RRTConnect``, ...) run through OMPL's own
  ``ompl.tools.Benchmark`` and are logged as ``geometric_<Class>``; they
  optimise length, and crowdplan *measures* the crowd cost of their path;
* **closed-loop runs** (``kind = "closed_loop"``) are one episode of
  :func:`crowdplan.sim.simulate` each, with OMPL's ``time``, ``solved``,
  ``status`` and ``solution length`` filled from the episode and the metrics of
  :data:`CLOSED_LOOP_PROPERTIES` beside them.

Beside OMPL's standard properties every record has crowdplan's extras
(``solution cost``, ``crowd cost``, ``expected people met``, ``exact collision
free``, ...).  Every property, the status codes of a closed-loop episode and its
progress rows: ``docs/design/experiment-files.md``, "One run's record".
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime
import math
import os
import platform
import socket
import time
import traceback
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from crowdplan.bench.experiment import OMPL_PREFIX, CrowdSpec, RunSpec, _load_grid, ompl_setter
from crowdplan.bench.ompl_log import OUTCOME_ENUM, STATUS
from crowdplan.core import (
    GoalOccupied,
    GoalOutsideMapBounds,
    NoValidPathFound,
    PlannerTimedOut,
    PlanningError,
    StartOccupied,
    StartOutsideMapBounds,
)
from crowdplan.maps.grid import OccupancyGrid

__all__ = [
    "CLOSED_LOOP_PROPERTIES",
    "OUTCOME_ENUM",
    "execute_run",
    "proxemic_violations",
    "sim_config",
]

_OUTCOME_STATUS = {"success": "exact", "collision": "abort", "timeout": "timeout"}

# run property <- key of crowdplan.sim.metrics.compute_metrics (None: not a metric)
CLOSED_LOOP_PROPERTIES: tuple[tuple[str, str], ...] = (
    ("time to goal REAL", "time_to_goal"),
    ("path length REAL", "path_length"),
    ("path length ratio REAL", "path_length_ratio"),
    ("planned length REAL", "planned_length"),
    ("people collisions INTEGER", "people_collisions"),
    ("wall collision BOOLEAN", "wall_collision"),
    ("first collision time REAL", "first_collision_time"),
    ("min human distance REAL", "min_distance_to_people"),
    ("min wall clearance REAL", "min_wall_clearance"),
    ("time in personal space REAL", "personal_space_time"),
    ("discomfort fraction REAL", "discomfort_fraction"),
    ("peak acceleration REAL", "peak_acceleration"),
    ("peak jerk REAL", "peak_jerk"),
    ("speed violations INTEGER", "speed_violations"),
    ("acceleration violations INTEGER", "acceleration_violations"),
    ("replans INTEGER", "replans"),
    ("mpc solve time mean REAL", "solve_time_mean"),
    ("mpc solve time median REAL", "solve_time_median"),
    ("mpc solve time p95 REAL", "solve_time_p95"),
    ("mpc solve time max REAL", "solve_time_max"),
    ("mpc solves INTEGER", "solve_count"),
    ("people INTEGER", "n_people"),
    ("chair caused collisions INTEGER", "chair_caused_collisions"),
    ("passive collisions INTEGER", "passive_collisions"),
    ("min time to collision REAL", "min_time_to_collision"),
    ("discomfort time REAL", "discomfort_time"),
    ("rms jerk REAL", "rms_jerk"),
    ("path irregularity REAL", "path_irregularity"),
    ("intimate intrusions by chair INTEGER", "intrusions_intimate_by_chair"),
    ("intimate intrusions by people INTEGER", "intrusions_intimate_by_people"),
    ("personal intrusions by chair INTEGER", "intrusions_personal_by_chair"),
    ("personal intrusions by people INTEGER", "intrusions_personal_by_people"),
    ("spl REAL", "spl"),
    ("time stalled REAL", "time_stalled"),
)
_PROGRESS_PERIOD = 1.0  # simulated seconds between progress samples

_ERROR_STATUS: tuple[tuple[type[BaseException], str], ...] = (
    (PlannerTimedOut, "timeout"),
    (StartOccupied, "invalid_start"),
    (StartOutsideMapBounds, "invalid_start"),
    (GoalOccupied, "invalid_goal"),
    (GoalOutsideMapBounds, "invalid_goal"),
    (NoValidPathFound, "infeasible"),
    (PlanningError, "unknown"),
)


def execute_run(spec: RunSpec) -> dict[str, Any]:
    """Run one planning query and return its record (never raises for a planner failure).

    A planner error becomes a run with ``solved = 0`` and OMPL's status for it
    (timeout 4, invalid start 1 / goal 2, infeasible 9); any other exception
    is status 7 (Crash) with the traceback in ``error``.
    """
    if spec.kind not in ("plan", "closed_loop"):
        raise ValueError(f"run kind {spec.kind!r} is not supported by this worker")
    t0 = time.perf_counter()
    started = datetime.datetime.now().strftime("%Y-%m-%d %H:%M:%S")
    if spec.kind == "closed_loop":
        record = _run_closed_loop(spec)
    else:
        problem = _problem(spec)
        if spec.planner.is_ompl:
            record = _run_ompl(spec, problem)
        else:
            record = _run_crowdplan(spec, problem)
    optimal = spec.experiment.query.optimal_length
    if optimal is not None:  # a MovingAI query: its published optimum, for length / optimal
        record["properties"]["optimal length REAL"] = optimal
    record.update(
        key=spec.key,
        spec=spec.to_dict(),
        log_name=spec.planner.log_name,
        wall_s=time.perf_counter() - t0,
        started=started,
        host=socket.gethostname(),
        pid=os.getpid(),
    )
    return record


# ---------------------------------------------------------------- problems
@lru_cache(maxsize=16)
def _crowd_probabilities(map_spec: str, crowd: CrowdSpec) -> NDArray[np.float64] | None:
    grid = _load_grid(map_spec)
    if crowd.scenario == "none":
        return None
    if crowd.scenario == "density":
        values = np.load(crowd.density, allow_pickle=False).astype(np.float64)
        if values.shape != grid.shape:
            raise ValueError(f"density {crowd.density} has shape {values.shape}, map {grid.shape}")
        return values
    from crowdplan.costmaps.crowd_layer import CrowdLayerConfig, simulated_density

    pois = None
    if map_spec == "station":
        from crowdplan.maps.station import STATION_POIS

        pois = STATION_POIS
    config = CrowdLayerConfig(people=crowd.people, seconds=crowd.seconds, seed=crowd.seed)
    return simulated_density(grid, config, pois).probabilities()


@lru_cache(maxsize=16)
def _cost_field(
    map_spec: str, crowd: CrowdSpec, weight: float, radius: float
) -> NDArray[np.float64] | None:
    probabilities = _crowd_probabilities(map_spec, crowd)
    if probabilities is None or weight == 0:
        return None
    from crowdplan.costmaps import PlanningCost
    from crowdplan.costmaps.crowd_layer import crowd_layer

    grid = _load_grid(map_spec)
    return PlanningCost(grid, [crowd_layer(probabilities, grid, radius, weight)]).per_metre()


def _problem(spec: RunSpec) -> Any:
    from crowdplan.planners.base import Problem

    exp = spec.experiment
    grid = _load_grid(exp.map)
    return Problem(
        grid,
        exp.query.start,
        exp.query.goal,
        robot_radius=spec.robot_radius,
        cost=_cost_field(exp.map, exp.crowd, exp.crowd_weight, spec.robot_radius),
        unknown=spec.unknown,
        seed=spec.seed,
        time_limit=exp.budget.time_limit,
        max_iterations=spec.max_iterations,
    )


# ----------------------------------------------------------------- metrics
def _path_metrics(spec: RunSpec, problem: Any, positions: NDArray[np.float64] | None) -> dict:
    """crowdplan's extra run properties for a path (None: an unsolved run)."""
    from crowdplan.maps.collision import DiscChecker
    from crowdplan.planners.rrtstar import path_cost

    out: dict[str, Any] = {"min human distance REAL": None, "replans INTEGER": 0}
    if positions is None:
        return out
    length, crowd = path_cost(problem, positions)
    checker = DiscChecker(problem.grid, problem.robot_radius, problem.unknown)
    weight = spec.experiment.crowd_weight
    out.update(
        {
            "solution length REAL": length,
            "crowd cost REAL": crowd,
            "expected people met REAL": crowd / weight if weight > 0 else None,
            "exact collision free BOOLEAN": checker.path_free(positions),
        }
    )
    return out


def _status_of(exc: BaseException) -> str:
    for cls, status in _ERROR_STATUS:
        if isinstance(exc, cls):
            return status
    return "crash"


# --------------------------------------------------------------- crowdplan
def _run_crowdplan(spec: RunSpec, problem: Any) -> dict[str, Any]:
    from crowdplan.planners.base import make_planner, planner_config_type

    options = dict(spec.planner.options)
    config_type = planner_config_type(spec.planner.planner)
    settings = {"planner": spec.planner.planner}
    if config_type is not None:
        settings.update({k: str(v) for k, v in dataclasses.asdict(config_type(**options)).items()})
    planner = make_planner(spec.planner.planner, **options)
    _warm_up(planner, problem.cost is not None)
    t0 = time.perf_counter()
    try:
        result = planner.plan(problem)
    except Exception as exc:  # a failed run is data, not an error of the campaign
        stats = getattr(exc, "stats", None)
        status = _status_of(exc)
        props = {
            "time REAL": stats.time_s if stats else time.perf_counter() - t0,
            "solved BOOLEAN": False,
            "status ENUM": STATUS[status],
            "iterations INTEGER": stats.iterations if stats else None,
            "graph states INTEGER": stats.tree_size if stats else None,
            **_path_metrics(spec, problem, None),
        }
        error = f"{type(exc).__name__}: {exc}"
        if status == "crash":
            error += "\n" + traceback.format_exc()
        return _record(spec, settings, props, [], None, error, deterministic=False)
    s = result.stats
    props = {
        "time REAL": s.time_s,
        "solved BOOLEAN": True,
        "status ENUM": STATUS["exact"],
        "approximate solution BOOLEAN": False,
        "solution cost REAL": result.cost.total,
        "proxemic cost REAL": result.cost.proxemic,
        "prediction cost REAL": result.cost.prediction,
        "iterations INTEGER": s.iterations,
        "expansions INTEGER": s.expansions,
        "graph states INTEGER": s.tree_size,
        "seed INTEGER": s.seed,
        **_path_metrics(spec, problem, result.positions),
    }
    props["solution length REAL"] = result.length
    props["crowd cost REAL"] = result.cost.crowd
    history = [(t, c) for t, c in s.extra.get("cost_over_time", []) if math.isfinite(c)]
    if not history:  # one-shot planners: the cost is known from the time they return
        history = [(s.time_s, result.cost.total)]
    progress = [{"time REAL": t, "best cost REAL": c} for t, c in history]
    deterministic = bool(s.extra.get("deterministic", s.extra.get("stopped_by") != "time"))
    return _record(spec, settings, props, progress, result.positions, None, deterministic)


_WARM: set[tuple[str, bool]] = set()


def _warm_up(planner: Any, with_cost: bool) -> None:
    """Plan once on a tiny map before the first timed run of a planner in this process.

    The first call of a numba kernel compiles it (or loads it from the cache),
    which would be counted as the first run's planning time on every worker.
    """
    from crowdplan.planners.base import Problem

    key = (planner.name, with_cost)
    if key in _WARM:
        return
    _WARM.add(key)
    grid = OccupancyGrid(np.zeros((20, 20), np.int8), resolution=0.1)
    cost = np.full(grid.shape, 0.5) if with_cost else None
    tiny = Problem(grid, (0.25, 0.25), (1.75, 1.75), cost=cost, time_limit=0.5, max_iterations=50)
    with contextlib.suppress(
        Exception
    ):  # a planner unfit for the tiny map warms up on its first run
        planner.plan(tiny)


def _record(
    spec: RunSpec,
    settings: dict[str, str],
    properties: dict[str, Any],
    progress: list[dict[str, Any]],
    positions: NDArray[np.float64] | None,
    error: str | None,
    deterministic: bool,
) -> dict[str, Any]:
    props = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in properties.items()}
    props["deterministic BOOLEAN"] = deterministic
    return {
        "settings": settings,
        "properties": props,
        "progress": progress,
        "path": None if positions is None else np.round(positions, 9).tolist(),
        "error": error,
        "deterministic": deterministic,
    }


# ------------------------------------------------------------- closed loop
def sim_config(spec: RunSpec) -> Any:
    """The :class:`crowdplan.sim.SimConfig` of a closed-loop run (a function of the spec).

    The budget of each planning call (``planner_time_limit``, the iteration
    cap) and the campaign's ``unknown`` go to a planner's navigator only: a
    replanner (``rrtx``) makes no planning calls and never read them.

    Examples
    --------
    >>> from crowdplan.bench.experiment import parse_experiment
    >>> campaign = parse_experiment('''
    ... name = "loop"
    ... kind = "closed_loop"
    ... seed = 5
    ... [[maps]]
    ... map = "station"
    ... queries = [{start = [20.0, 1.5], goal = [20.0, 5.0]}]
    ... [[planners]]
    ... planner = "rrtstar"
    ... tracker = "pure_pursuit"
    ... [[crowds]]
    ... scenario = "circle_crossing"
    ... people = 4
    ... [[budgets]]
    ... time_limit = 20.0
    ... planner_time_limit = 0.5
    ... ''', "loop.toml")
    >>> cfg = sim_config(campaign.runs()[0])
    >>> cfg.planner, cfg.tracker, cfg.scenario, cfg.n_people, cfg.seed, cfg.time_limit
    ('rrtstar', 'pure_pursuit', 'circle_crossing', 4, 5, 20.0)
    >>> cfg.navigator.planner_time_limit, cfg.geometry.planning_radius
    (0.5, 0.6)
    """
    from crowdplan.navigation import NavigatorConfig, replanner_names
    from crowdplan.robots import RobotGeometry
    from crowdplan.sim import SimConfig

    exp = spec.experiment
    crowd = exp.crowd
    planning: dict[str, Any] = {}
    if spec.planner.planner not in replanner_names():
        planning = {
            "planner_time_limit": exp.budget.planner_time_limit,
            "planner_max_iterations": spec.max_iterations,
            "unknown": spec.unknown,
        }
    navigator = NavigatorConfig(**dict(spec.navigator or ()), seed=spec.seed, **planning)
    extra = {} if crowd.people_see_robot is None else {"people_see_robot": crowd.people_see_robot}
    return SimConfig(
        map=exp.map,
        geometry=RobotGeometry(planning_radius=spec.robot_radius),
        scenario=None if crowd.scenario == "none" else crowd.scenario,
        n_people=crowd.people if crowd.scenario != "none" else 0,
        seed=spec.seed,
        crowd_simulator=crowd.simulator or "orca",
        start=tuple(exp.query.start),
        goal=tuple(exp.query.goal),
        planner=spec.planner.planner,  # passed through: the navigator builds it
        planner_options=dict(spec.planner.options),
        tracker=spec.planner.tracker or "mpc",
        navigator=navigator,
        time_limit=exp.budget.time_limit,
        record_scans=False,
        **extra,
    )


def _run_closed_loop(spec: RunSpec) -> dict[str, Any]:
    """One closed-loop episode; a failure to start is a run with its status, not an error."""
    from crowdplan.sim import simulate

    config = sim_config(spec)
    settings = {
        "planner": spec.planner.planner,
        "tracker": str(config.tracker),
        **{f"option_{k}": str(v) for k, v in spec.planner.options},
        **{
            f"navigator_{k}": str(v)
            for k, v in dataclasses.asdict(config.navigator).items()
            if k != "seed"
        },
    }
    deterministic = closed_loop_reproducible(config)
    t0 = time.perf_counter()
    try:
        result = simulate(config, progress=False)
    except Exception as exc:  # a run that cannot start is data, not an error of the campaign
        status = _status_of(exc)
        outcome = "no_path" if isinstance(exc, PlanningError) else "crash"
        props = {
            "time REAL": 0.0,
            "solved BOOLEAN": False,
            "status ENUM": STATUS[status],
            "outcome ENUM": OUTCOME_ENUM.index(outcome),
            "collision BOOLEAN": False,
            "wall time REAL": time.perf_counter() - t0,
            "seed INTEGER": spec.seed,
        }
        error = f"{type(exc).__name__}: {exc}"
        if status == "crash":
            error += "\n" + traceback.format_exc()
        return _record(spec, settings, props, [], None, error, deterministic=False)
    wall = time.perf_counter() - t0
    m = result.metrics
    success = bool(m["success"])
    props: dict[str, Any] = {
        "time REAL": float(m["duration"]),
        "solved BOOLEAN": success,
        "status ENUM": STATUS[_OUTCOME_STATUS.get(result.outcome, "unknown")],
        "outcome ENUM": OUTCOME_ENUM.index(result.outcome)
        if result.outcome in OUTCOME_ENUM
        else OUTCOME_ENUM.index("crash"),
        "solution length REAL": float(m["path_length"]) if success else None,
        "collision BOOLEAN": bool(m["wall_collision"] or m["people_collisions"]),
        "wall time REAL": wall,
        "seed INTEGER": spec.seed,
    }
    for name, key in CLOSED_LOOP_PROPERTIES:
        value = m.get(key)
        props[name] = None if value is None else _plain_number(value, name)
    props["proxemic violations INTEGER"] = proxemic_violations(result)
    control = result.control
    states = control["state"]
    step = max(1, round(_PROGRESS_PERIOD / config.control_dt))
    goal = np.asarray(result.goal[:2])
    progress = [
        {
            "time REAL": float(t),
            "distance to goal REAL": float(np.hypot(*(states[k, :2] - goal))),
        }
        for k, t in list(enumerate(control["t"]))[::step]
    ]
    final = float(np.hypot(*(result.states[-1, :2] - goal)))
    progress.append({"time REAL": float(result.t[-1]), "distance to goal REAL": final})
    path = np.vstack([states[:, :2], result.states[-1:, :2]])
    # A planner may know better than its config (PRM* checks its cap between timed solves).
    deterministic &= all(
        bool(p.stats.extra.get("deterministic", True)) for p in result.plans if p is not None
    )
    return _record(spec, settings, props, progress, path, None, deterministic)


def closed_loop_reproducible(config: Any) -> bool:
    """Whether a closed-loop run is a function of its config (any machine, any executor).

    It is when no planning call can stop on the wall clock: the navigator sets
    no ``planner_time_limit``, and either it caps each call's iterations
    (``planner_max_iterations``) or the planner has no wall-clock default budget
    (its config dataclass has no ``time_limit`` field and the options set none:
    A*, lattice A*, RRT*-MP, RRTX). The tracker and the crowd are seeded and
    iteration-bounded. A run's planners can still say otherwise
    (``stats.extra["deterministic"]``, checked after the run).

    Examples
    --------
    >>> from crowdplan.navigation import NavigatorConfig
    >>> from crowdplan.sim import SimConfig
    >>> closed_loop_reproducible(SimConfig(planner="rrtstar", planner_options={}))
    False
    >>> capped = NavigatorConfig(planner_max_iterations=1000)
    >>> closed_loop_reproducible(SimConfig(planner="rrtstar", planner_options={}, navigator=capped))
    True
    >>> closed_loop_reproducible(SimConfig(planner="astar"))
    True
    """
    from crowdplan.planners import planner_config_type

    nav = config.navigator
    if nav.planner_time_limit is not None:
        return False
    if nav.planner_max_iterations is not None:
        return True
    if not isinstance(config.planner, str):
        return False  # a planner object: nothing says how it stops
    config_type = planner_config_type(config.planner)
    fields = {f.name for f in dataclasses.fields(config_type)} if config_type else set()
    return "time_limit" not in fields and "time_limit" not in dict(config.planner_options)


def proxemic_violations(result: Any) -> int:
    """Entries into personal space in a :class:`crowdplan.sim.SimResult`, counted per person.

    A person is inside while their centre is closer than the metrics' personal
    space (``config.limits.personal_space``, Hall's 1.2 m) to the chair's
    footprint, as for ``personal_space_time``; each person's False -> True
    transitions count, one already inside at the start counts once.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> from crowdplan.sim.metrics import MetricLimits
    >>> from crowdplan.robots import RobotGeometry
    >>> cfg = SimpleNamespace(geometry=RobotGeometry(), limits=MetricLimits())
    >>> states = np.zeros((4, 5))
    >>> people = np.array([[[3.0, 0]], [[1.0, 0]], [[3.0, 0]], [[1.5, 0]]])  # out, in, out, in
    >>> proxemic_violations(SimpleNamespace(config=cfg, states=states, people=people,
    ...                                     people_radii=np.array([0.3])))
    2
    """
    from crowdplan.sim.metrics import people_boundary_distances

    cfg = result.config
    people = np.asarray(result.people)
    if people.ndim != 3 or people.shape[1] == 0:
        return 0
    radii = np.asarray(result.people_radii, dtype=np.float64)
    d = people_boundary_distances(
        result.states[:, :3], people, radii, cfg.geometry.body_radius, cfg.geometry.footprint
    )
    inside = (d + radii[None, :]) < cfg.limits.personal_space
    padded = np.vstack([np.zeros((1, inside.shape[1]), bool), inside])
    return int((padded[1:] & ~padded[:-1]).sum())


def _plain_number(value: Any, name: str) -> Any:
    kind = name.rsplit(" ", 1)[-1]
    if kind == "BOOLEAN":
        return bool(value)
    if kind == "INTEGER":
        return int(value)
    value = float(value)
    return value if math.isfinite(value) else None


# -------------------------------------------------------------------- OMPL
def _parse(value: str, name: str) -> Any:
    """An OMPL run-property string as a number (its type is the name's last word)."""
    kind = name.rsplit(" ", 1)[-1]
    if value == "" or value.lower() in ("nan", "inf", "-inf"):
        return None
    if kind in ("INTEGER", "BOOLEAN", "ENUM"):
        return int(float(value))
    return float(value)


@contextlib.contextmanager
def _quiet_ompl():
    from ompl import util as ou

    level = ou.getLogLevel()
    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    try:
        yield
    finally:
        ou.setLogLevel(level)


def _run_ompl(spec: RunSpec, problem: Any) -> dict[str, Any]:
    """One run of an unmodified OMPL planner through ``ompl.tools.Benchmark``."""
    from ompl import geometric as og
    from ompl import tools as ot
    from ompl import util as ou

    name = spec.planner.planner[len(OMPL_PREFIX) :]
    options = dict(spec.planner.options)
    simplify = bool(options.pop("simplify", False))
    try:
        problem.check_endpoints()
    except PlanningError as exc:
        props = {"time REAL": 0.0, "solved BOOLEAN": False, "status ENUM": STATUS[_status_of(exc)]}
        return _record(spec, {}, props, [], None, f"{type(exc).__name__}: {exc}", False)
    with _quiet_ompl():
        ou.RNG.setSeed(max(1, spec.seed))  # before any OMPL object that samples exists
        setup = _simple_setup(problem)
        planner = getattr(og, name)(setup.getSpaceInformation())
        for key, value in options.items():
            getattr(planner, ompl_setter(key))(value)
        bench = ot.Benchmark(setup, spec.experiment.name)
        bench.addPlanner(planner)
        request = ot.Request(
            maxTime=spec.experiment.budget.time_limit,
            maxMem=8192.0,
            runCount=1,
            displayProgress=False,
            saveConsoleOutput=False,
            simplify=simplify,
        )
        bench.benchmark(request)
        data = bench.getRecordedExperimentData().planners[0]
        run = data.runs[0].to_dict()
        series = data.runsProgressData[0] if data.runsProgressData else []
        positions = _ompl_solution(setup, problem)
        settings = {k: str(v) for k, v in data.common.to_dict().items()}
        planner.clear()
        del bench, planner, setup
    props = {k: _parse(v, k) for k, v in run.items()}
    metrics = _path_metrics(spec, problem, positions)
    # OMPL's own solution length stays; crowdplan's measurement has its own name
    metrics["crowdplan length REAL"] = metrics.pop("solution length REAL", None)
    props.update(metrics)
    if positions is not None:
        props["solution cost REAL"] = props["crowdplan length REAL"] + props["crowd cost REAL"]
    progress = [{k: _parse(v, k) for k, v in sample.items()} for sample in series]
    settings["simplify"] = str(simplify)
    return _record(spec, settings, props, progress, positions, None, deterministic=False)


def _simple_setup(problem: Any) -> Any:
    """OMPL ``SimpleSetup`` in the map's local metric frame, validity from the inflated grid.

    The same space as crowdplan's OMPL adapters: ``(u, v) * resolution``,
    motions checked every half cell (OMPL's 1 % of the extent steps over
    walls on a large map).
    """
    from ompl import base as ob
    from ompl import geometric as og

    grid: OccupancyGrid = problem.grid
    res = grid.resolution
    blocked = problem.blocked()
    space = ob.RealVectorStateSpace(2)
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(0, 0.0)
    bounds.setHigh(0, grid.width * res)
    bounds.setLow(1, 0.0)
    bounds.setHigh(1, grid.height * res)
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)
    free = np.pad(~blocked, ((0, 1), (0, 1)), constant_values=False)
    width, inv = free.shape[1], 1.0 / res
    flat = free.ravel().tobytes()  # a bytes lookup is the cheapest Python callback

    def valid(state: Any) -> bool:
        return flat[int(state[1] * inv) * width + int(state[0] * inv)] == 1

    setup.setStateValidityChecker(valid)
    si = setup.getSpaceInformation()
    si.setStateValidityCheckingResolution(0.5 * res / si.getMaximumExtent())
    states = []
    for xy in (problem.start, problem.goal):
        local = grid.world_to_grid(xy[:2])[0] * res
        state = si.allocState()
        state[0], state[1] = float(local[0]), float(local[1])
        states.append(state)
    setup.setStartAndGoalStates(states[0], states[1], float(np.finfo(float).eps))
    return setup


def _ompl_solution(setup: Any, problem: Any) -> NDArray[np.float64] | None:
    if not setup.haveExactSolutionPath():
        return None
    path = setup.getSolutionPath()
    local = np.array(
        [[path.getState(i)[0], path.getState(i)[1]] for i in range(path.getStateCount())]
    )
    world = problem.grid.grid_to_world(local / problem.grid.resolution)
    world[0], world[-1] = problem.start[:2], problem.goal[:2]
    return world


def machine_info() -> str:
    """One line about this machine, for the logs' cpuinfo block."""
    cpu = platform.processor() or platform.machine()
    return f"{cpu}, {os.cpu_count()} CPUs, {platform.platform()}"
