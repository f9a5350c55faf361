"""The closed loop: world, wheelchair, lasers, cameras and a navigator.

Every ``control_dt`` seconds (0.2 s, the MPC's ``tau``): both lasers sweep the
*world* grid and the people's discs, the ceiling cameras (``cameras``) count
people; the navigator is called exactly as navigation code calls it,
``navigator.step((x, y, th, v, w), t, scans, people, camera_counts)``; its
command is applied for the whole period, the chair integrated in steps of
``robot.dt`` (0.02 s) with the joystick in the loop and the crowd in steps of
``crowd_dt`` (0.1 s); collisions are checked at every integration step.

A run ends with ``success`` (the tracker done, the chair's centre within
``goal_tolerance`` of the goal), ``collision`` (with ``stop_on_collision``) or
``timeout`` at ``time_limit`` (default ``30 s + 3 L / 0.55 m/s`` for a first
path of length ``L``); a failing first plan raises its planning error.  With a
replanner (``planner="rrtx"``, options :class:`crowdplan.planners.rrtx.RRTXConfig`
fields) the navigator updates it at 5 Hz with the true tracks, and the metrics
add ``invalid_updates``; every run reports the planning steps' wall time
(``planning_time_median`` / ``_p95`` / ``_max``).  Scenarios with their own map
(``corridor_flow``, ``corridor_head_on``) need ``map=None``.

Not modelled: delays beyond the actuator lag, computation time (measured, but
the clock does not wait), localisation error and people-tracking error.  The
loop step by step: ``docs/design/metrics.md``.

Examples
--------
>>> cfg = SimConfig(map="station", start=(20.0, 1.5, 1.5708), goal=(20.0, 5.0),
...                 tracker="pure_pursuit", scenario=None)
>>> result = simulate(cfg, progress=False)
>>> result.outcome, result.metrics["wall_collision"]
('success', False)
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm

from crowdplan.core import InvalidArgument
from crowdplan.core.fields import integer, positive, validate
from crowdplan.core.plugins import TRACKERS
from crowdplan.costmaps.density import CameraLayout
from crowdplan.humans.replay import Replay
from crowdplan.humans.simulation import RobotState
from crowdplan.maps.grid import OccupancyGrid
from crowdplan.navigation import Navigator, NavigatorConfig
from crowdplan.robots.geometry import RobotGeometry
from crowdplan.sim.lidar import DEFAULT_MOUNTS, LaserConfig, LaserMount, LaserScanner
from crowdplan.sim.metrics import (
    MetricLimits,
    compute_metrics,
    disc_wall_distance,
    people_boundary_distances,
    swept_people_contacts,
)
from crowdplan.sim.robot import Wheelchair, WheelchairModel
from crowdplan.sim.world import (
    Box,
    CrowdWorld,
    add_boxes,
    build_scenario,
    clear_of_robot,
    tile_cameras,
)

__all__ = ["SimConfig", "SimResult", "make_tracker", "simulate", "tracker_names"]

_CORRIDOR_END_GAP = 1.5  # m from a corridor's end walls to the default start and goal


def tracker_names() -> list[str]:
    """Tracker names :class:`SimConfig` accepts (:data:`crowdplan.core.plugins.TRACKERS`)."""
    return TRACKERS.names()


def make_tracker(name: str) -> Any:
    """A new tracker by name, with default parameters.

    ``"mpc"`` is :class:`crowdplan.tracking.wheelchair.WheelchairMPC`, ``"pure_pursuit"``
    :class:`crowdplan.tracking.pure_pursuit.PurePursuit`.

    Raises
    ------
    InvalidArgument
        Unknown name (the message lists the names).
    """
    return TRACKERS.make(name)


@dataclass(frozen=True)
class SimConfig:
    """Everything one closed-loop run depends on (the run is a function of it).

    Parameters
    ----------
    map : str, OccupancyGrid or None
        The planner's map: a bundled name or map file (:func:`crowdplan.maps.bundled.load_map`)
        or a grid; None for a scenario that brings its own (its ``Scenario.grid``:
        ``corridor_flow``, ``corridor_head_on``).
    scenario : str or None
        Crowd scenario name (:func:`crowdplan.humans.scenario_names`); None: nobody.
    n_people : int
        People requested from the scenario (fewer may be placed, see
        :func:`crowdplan.sim.world.build_scenario`).
    seed : int
        Seeds the scenario, the crowd simulator and the laser noise.
    crowd_simulator : str
        ``"orca"`` or ``"social_force"``.
    people_see_robot : bool or None
        Whether people avoid the chair (None: the scenario's own setting,
        invisible for CrowdNav's scenarios).
    start, goal : tuple or None
        ``(x, y, yaw)`` and ``(x, y)`` or ``(x, y, yaw)``; None takes the bundled
        map's demo start and goal (or the corridor's ends).
    planner, planner_options : str, mapping
        Planner or replanner name and options (default A* with shortcutting;
        ``"rrtx"``: the RRTX replanner, options are ``RRTXConfig`` fields).
    tracker : str or callable
        ``"mpc"``, ``"pure_pursuit"`` or a zero-argument factory of a tracker.
    navigator : NavigatorConfig
        Waypoint spacing, replanning policy.
    geometry : RobotGeometry
        The chair's body (collisions; the footprint if given), the planning
        radius and P's margin: one definition the navigator and the tracker
        are given (a tracker factory's radii must agree with it).
    robot : WheelchairModel
        Joystick in the loop, lag, integration step.
    lasers : tuple of LaserMount
        Where the scanners sit on the chair; ``laser`` their beams and noise.
    boxes : tuple of (xmin, ymin, xmax, ymax)
        Obstacles in the world that the planner's map lacks.
    cameras : bool or None
        Count people with ceiling cameras tiling the map (``camera_size`` m squares)
        and hand the navigator every control step's counts
        (``Navigator.step(camera_counts=...)``), which its crowd-density layer
        averages; None (default): cameras exactly when ``navigator.crowd_weight > 0``
        (without cameras that weight has nothing to weigh). None is resolved to a
        bool when the config is made.
    people_tracks : bool
        Give the navigator the true people tracks.
    control_dt, crowd_dt : float
        Control period and crowd step, s; ``crowd_dt`` must divide ``control_dt``
        and be a multiple of ``robot.dt``.
    time_limit : float or None
        Simulated seconds before a timeout (None: from the first path, module docstring).
    goal_tolerance : float
        Largest distance of the chair's centre from the goal that counts as arrived, m.
    stop_on_collision : bool
        End the run at the first collision.
    record_scans : bool
        Keep every step's scan points, obstacles and MPC diagnostics (for the animation).
    limits : MetricLimits
        Speed, acceleration and personal-space limits of the metrics.
    replay : Replay or None
        A recorded crowd replayed instead of a scenario (:mod:`crowdplan.humans.replay`):
        needs ``scenario=None`` and ``people_see_robot`` False or None (recorded people
        cannot see the chair); :func:`crowdplan.sim.replay.replay_config` builds the
        config of an episode.
    """

    map: str | OccupancyGrid | None = "station"
    scenario: str | None = "random_destinations"
    n_people: int = integer(10, ge=0)
    seed: int = 0
    crowd_simulator: str = "orca"
    people_see_robot: bool | None = True
    start: tuple[float, ...] | None = None
    goal: tuple[float, ...] | None = None
    planner: str = "astar"
    planner_options: Mapping[str, Any] = field(default_factory=lambda: {"shortcut": True})
    tracker: str | Callable[[], Any] = "mpc"
    navigator: NavigatorConfig = field(default_factory=NavigatorConfig)
    geometry: RobotGeometry = field(default_factory=RobotGeometry)
    robot: WheelchairModel = field(default_factory=WheelchairModel)
    lasers: tuple[LaserMount, ...] = DEFAULT_MOUNTS
    laser: LaserConfig = field(default_factory=LaserConfig)
    boxes: tuple[Box, ...] = ()
    cameras: bool | None = None
    camera_size: float = positive(5.0)
    people_tracks: bool = True
    control_dt: float = positive(0.2)
    crowd_dt: float = positive(0.1)
    time_limit: float | None = positive(None, none=True, finite=False, unit="s")
    goal_tolerance: float = positive(0.3)
    stop_on_collision: bool = True
    record_scans: bool = True
    limits: MetricLimits = field(default_factory=MetricLimits)
    replay: Replay | None = None

    def __post_init__(self) -> None:
        if isinstance(self.tracker, str) and self.tracker not in TRACKERS:
            raise InvalidArgument(
                f"no tracker named {self.tracker!r}; trackers: {', '.join(TRACKERS.names())}"
            )
        validate(self)
        if not _divides(self.crowd_dt, self.control_dt) or not _divides(
            self.robot.dt, self.crowd_dt
        ):
            raise InvalidArgument(
                f"crowd_dt ({self.crowd_dt}) must divide control_dt ({self.control_dt}) and "
                f"be a multiple of robot.dt ({self.robot.dt})"
            )
        if not self.lasers:
            raise InvalidArgument("at least one laser mount is needed")
        if not isinstance(self.geometry, RobotGeometry):
            raise InvalidArgument(
                f"SimConfig.geometry must be a RobotGeometry, got {type(self.geometry).__name__}"
            )
        object.__setattr__(self, "boxes", tuple(tuple(b) for b in self.boxes))
        if self.replay is not None:
            if not isinstance(self.replay, Replay):
                raise InvalidArgument(
                    f"SimConfig.replay must be a Replay, got {type(self.replay).__name__}"
                )
            if self.scenario is not None:
                raise InvalidArgument(
                    f"SimConfig.replay brings its own people: set scenario=None, "
                    f"got {self.scenario!r}"
                )
            if self.people_see_robot:
                raise InvalidArgument(
                    "SimConfig.replay: recorded people cannot see the chair: "
                    "set people_see_robot=False"
                )
        if self.cameras is None:
            object.__setattr__(self, "cameras", self.navigator.crowd_weight > 0)


def _divides(small: float, big: float) -> bool:
    n = round(big / small)
    return n >= 1 and math.isclose(n * small, big, rel_tol=1e-9, abs_tol=1e-12)


@dataclass(frozen=True, eq=False)
class SimResult:
    """A finished run: its metrics and everything needed to plot and animate it.

    Attributes
    ----------
    config : SimConfig
    outcome : str
        ``"success"``, ``"collision"`` or ``"timeout"``.
    metrics : dict
        :func:`crowdplan.sim.metrics.compute_metrics`.
    world, planner_map : OccupancyGrid
        The world the chair moved in and the map the planner knew.
    start, goal : ndarray
    t, states : ndarray
        Fine steps (F,) and chair states (F, 5) ``(x, y, th, v, w)``.
    people, people_radii : ndarray
        People's centres (F, N, 2) and radii (N,).
    control : dict of ndarray
        Per control step (K,): ``t``, ``state`` (K, 5), ``v_cmd``, ``w_cmd``,
        ``joystick`` (K, 2, NaN without), ``executed`` (K, 2), ``status``,
        ``solve_time``, ``replanned``, ``n_obstacles``.
    paths : list of (float, ndarray)
        Each plan's time and path (N, 2).
    plans : list of PlanResult or None
        Each plan as its planner returned it, one per entry of ``paths``
        (``plans[i].cost.crowd`` holds the density layer's share,
        ``plans[i].stats`` the planner's budget use); None for a replanner's
        update (it returns no ``PlanResult``).
    density : ndarray or None
        The navigator's crowd-density layer (H, W) at the end of the run
        (occupancy probability per cell of the planner's map, from the camera
        counts); None without cameras.
    replan_errors : list of (float, str)
        With a replanner: the time and the navigator's message of every update
        without a valid path (``metrics["invalid_updates"]`` counts them).
    frames : list of dict
        Per control step, if recorded: ``scan_points``, ``obstacles``,
        ``prediction``, ``half_planes``, ``waypoints``; with a replanner also
        ``timed_path`` (positions (N, 2), times (N,), valid) and ``people``
        (the :class:`~crowdplan.humans.state.Pedestrians` it was given).
    """

    config: SimConfig
    outcome: str
    metrics: dict[str, Any]
    world: OccupancyGrid
    planner_map: OccupancyGrid
    start: NDArray[np.float64]
    goal: NDArray[np.float64]
    t: NDArray[np.float64]
    states: NDArray[np.float64]
    people: NDArray[np.float64]
    people_radii: NDArray[np.float64]
    control: dict[str, NDArray]
    paths: list[tuple[float, NDArray[np.float64]]]
    frames: list[dict[str, Any]]
    plans: list[Any] = field(default_factory=list)
    density: NDArray[np.float64] | None = None
    replan_errors: list[tuple[float, str]] = field(default_factory=list)


# ---------------------------------------------------------------- setting up
def _load_grid(spec: str | OccupancyGrid | None) -> tuple[OccupancyGrid | None, str]:
    if spec is None or isinstance(spec, OccupancyGrid):
        return spec, "" if spec is None else spec.name
    from crowdplan.maps.bundled import load_map

    return load_map(spec), str(spec)


def _endpoints(
    cfg: SimConfig, grid: OccupancyGrid, map_name: str
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    start, goal = cfg.start, cfg.goal
    if start is None or goal is None:
        from crowdplan.maps.bundled import bundled_maps

        entry = bundled_maps().get(map_name)
        if entry is not None:
            d_start = (*entry.demo_start, _heading(entry.demo_start, entry.demo_goal))
            d_goal = entry.demo_goal
        elif grid.name.startswith("corridor"):
            xmin, ymin, xmax, ymax = grid.bounds()
            cy = (ymin + ymax) / 2
            d_start, d_goal = (xmin + _CORRIDOR_END_GAP, cy, 0.0), (xmax - _CORRIDOR_END_GAP, cy)
        else:
            raise InvalidArgument(
                f"map {grid.name!r} has no demo start and goal: give start and goal"
            )
        start = d_start if start is None else start
        goal = d_goal if goal is None else goal
    s = np.asarray(start, dtype=np.float64).reshape(-1)
    g = np.asarray(goal, dtype=np.float64).reshape(-1)
    if s.shape[0] == 2:
        s = np.array([*s, _heading(s, g)])
    if s.shape[0] != 3 or g.shape[0] not in (2, 3) or not np.all(np.isfinite([*s, *g])):
        raise InvalidArgument(
            f"start must be (x, y[, yaw]) and goal (x, y[, yaw]), got {start}, {goal}"
        )
    return s, g


def _heading(a: Any, b: Any) -> float:
    return float(math.atan2(b[1] - a[1], b[0] - a[0]))


def _build_tracker(spec: str | Callable[[], Any]) -> Any:
    return make_tracker(spec) if isinstance(spec, str) else spec()


@dataclass
class _Log:
    """What the loop records, as growing lists."""

    t: list = field(default_factory=list)
    states: list = field(default_factory=list)
    people: list = field(default_factory=list)
    ctrl: dict = field(
        default_factory=lambda: {
            k: []
            for k in (
                "t",
                "state",
                "v_cmd",
                "w_cmd",
                "joystick",
                "executed",
                "status",
                "solve_time",
                "replanned",
                "n_obstacles",
            )
        }
    )
    half_planes: list = field(default_factory=list)
    paths: list = field(default_factory=list)
    plans: list = field(default_factory=list)
    frames: list = field(default_factory=list)
    planning_times: list = field(default_factory=list)
    replan_errors: list = field(default_factory=list)  # (t, message) of invalid updates


# ------------------------------------------------------------------ the loop
def simulate(config: SimConfig, progress: bool = True) -> SimResult:
    """Run one closed-loop episode (module docstring) and return its record and metrics.

    Parameters
    ----------
    config : SimConfig
    progress : bool
        Show a tqdm progress bar (simulated seconds) on stderr.

    Raises
    ------
    InvalidArgument
        Bad configuration: unknown scenario, tracker or crowd simulator, a
        scenario that does not fit the map, ...
    MapError
        The map cannot be loaded (e.g. ``MapNotFound`` for an unknown name).
    PlanningError
        The first plan failed.
    """
    cfg = config
    base, map_name = _load_grid(cfg.map)
    people_scenario, base, start, goal = _crowd_and_endpoints(cfg, base, map_name)
    world = add_boxes(base, cfg.boxes)
    replay = cfg.replay.crowd() if cfg.replay is not None else None
    crowd = CrowdWorld(
        people_scenario, cfg.crowd_simulator, cfg.seed, cfg.people_see_robot, replay=replay
    )
    cameras: CameraLayout | None = tile_cameras(base, cfg.camera_size) if cfg.cameras else None
    nav = Navigator(
        base,
        _build_tracker(cfg.tracker),
        cfg.planner,
        cfg.navigator,
        planner_options=cfg.planner_options,
        cameras=cameras,
        geometry=cfg.geometry,
    )
    nav.set_goal(goal)
    chair = Wheelchair(cfg.robot, start)
    scanners = [
        LaserScanner(m, cfg.laser, seed=cfg.seed * 1000 + i) for i, m in enumerate(cfg.lasers)
    ]
    log = _Log()
    log.t.append(0.0)
    log.states.append(chair.state.copy())
    log.people.append(crowd.positions.copy())
    outcome = _run(cfg, world, crowd, cameras, nav, chair, scanners, goal, log, progress)
    return _result(cfg, outcome, world, base, start, goal, crowd, nav, log)


def _crowd_and_endpoints(
    cfg: SimConfig, base: OccupancyGrid | None, map_name: str
) -> tuple[Any, OccupancyGrid, NDArray, NDArray]:
    """The crowd, the planner's map and the chair's start and goal.

    With a map, the endpoints come from it and the crowd is placed around them;
    without one, from the map the scenario carries (:attr:`Scenario.grid`).
    """
    if cfg.scenario is None:
        if base is None:
            raise InvalidArgument("no map: give a map (or a scenario that brings its own)")
        return None, base, *_endpoints(cfg, base, map_name)
    if base is not None:
        start, goal = _endpoints(cfg, base, map_name)
        scenario, _ = build_scenario(
            cfg.scenario,
            cfg.n_people,
            cfg.seed,
            base,
            start,
            goal,
            cfg.geometry.body_radius,
            map_name=map_name,
        )
        return scenario, base, start, goal
    scenario, grid = build_scenario(
        cfg.scenario, cfg.n_people, cfg.seed, None, None, None, cfg.geometry.body_radius
    )
    if grid is None:
        raise InvalidArgument(
            f"scenario {cfg.scenario!r} brings no map of its own: give a map for it"
        )
    start, goal = _endpoints(cfg, grid, grid.name)
    return clear_of_robot(scenario, start, cfg.geometry.body_radius), grid, start, goal


def _run(
    cfg: SimConfig,
    world: OccupancyGrid,
    crowd: CrowdWorld,
    cameras: CameraLayout | None,
    nav: Navigator,
    chair: Wheelchair,
    scanners: list[LaserScanner],
    goal: NDArray,
    log: _Log,
    progress: bool,
) -> tuple[str, float | None]:
    """The fixed-rate loop; returns the outcome and the time the goal was reached."""
    n_crowd = round(cfg.control_dt / cfg.crowd_dt)
    t, k = 0.0, 0
    time_limit = cfg.time_limit
    bar = tqdm(
        total=time_limit,
        unit="s",
        file=sys.stderr,
        disable=not progress,
        desc="simulate",
        bar_format="{l_bar}{bar}| {n:.1f}/{total_fmt} s sim",
    )
    try:
        while True:
            out = _control_step(cfg, world, crowd, cameras, nav, chair, scanners, t, log)
            if time_limit is None:
                reach = max(_length(nav.path), float(np.hypot(*(goal[:2] - chair.state[:2]))))
                time_limit = 30.0 + 3.0 * reach / cfg.limits.v_max
                bar.total = round(time_limit, 1)  # shown as given: 198.7 s, not 198.7255...
                bar.refresh()
            if out.command.status == "done" and _at(chair, goal, cfg.goal_tolerance):
                return "success", t
            chair.apply(out.command)
            hit = False
            for _ in range(n_crowd):
                hit |= _integrate(cfg, world, crowd, chair, log)
                if hit and cfg.stop_on_collision:
                    break
            t = round((k + 1) * cfg.control_dt, 9)
            k += 1
            # Clamped: the last step may pass a time limit that is no multiple of control_dt.
            bar.update(max(0.0, min(t, time_limit) - bar.n))
            if hit and cfg.stop_on_collision:
                return "collision", None
            if t >= time_limit - 1e-9:
                return "timeout", None
    finally:
        bar.close()


def _control_step(
    cfg: SimConfig,
    world: OccupancyGrid,
    crowd: CrowdWorld,
    cameras: CameraLayout | None,
    nav: Navigator,
    chair: Wheelchair,
    scanners: list[LaserScanner],
    t: float,
    log: _Log,
) -> Any:
    people = crowd.people
    scans = [s.scan(world, chair.state, people.positions, people.radii) for s in scanners]
    counts = cameras.count(people.positions) if cameras is not None else None
    seen = people if cfg.people_tracks else None
    tic = time.perf_counter()
    out = nav.step(chair.state.copy(), t, scans, seen, counts)
    if out.replan_reason is not None:
        # The call's wall time less the tracker's solve: the planning (or update) time.
        log.planning_times.append(time.perf_counter() - tic - float(out.command.solve_time_s or 0))
        if nav.is_replanner and out.replan_error is not None:
            log.replan_errors.append((t, out.replan_error))
    cmd = out.command
    c = log.ctrl
    c["t"].append(t)
    c["state"].append(chair.state.copy())
    c["v_cmd"].append(cmd.v)
    c["w_cmd"].append(cmd.w)
    c["joystick"].append(cmd.joystick if cmd.joystick is not None else (np.nan, np.nan))
    c["executed"].append(chair.velocity_reference(cmd))
    c["status"].append(cmd.status)
    c["solve_time"].append(float(cmd.solve_time_s) if cmd.solve_time_s else np.nan)
    c["replanned"].append(out.replanned)
    c["n_obstacles"].append(len(out.obstacles))
    planes = cmd.info.get("half_planes") if isinstance(cmd.info, dict) else None
    log.half_planes.append(planes)
    if out.replanned:
        log.paths.append((t, out.path.copy()))
        log.plans.append(out.plan)
    if cfg.record_scans:
        log.frames.append(
            {
                "scan_points": out.scan_points.astype(np.float32),
                "obstacles": [np.asarray(o) for o in out.obstacles],
                "prediction": cmd.info.get("prediction"),
                "half_planes": planes,
                "waypoints": out.waypoints,
            }
        )
        timed = out.timed_path
        if timed is not None:
            log.frames[-1]["timed_path"] = (
                np.asarray(timed.positions, dtype=np.float64),
                np.asarray(timed.times, dtype=np.float64),
                bool(timed.valid),
            )
            log.frames[-1]["people"] = seen
    return out


def _integrate(
    cfg: SimConfig, world: OccupancyGrid, crowd: CrowdWorld, chair: Wheelchair, log: _Log
) -> bool:
    """One crowd step and the chair's steps inside it; whether a collision happened."""
    x, y, th, v, _ = chair.state
    robot = RobotState([x, y], [v * math.cos(th), v * math.sin(th)], cfg.geometry.body_radius)
    before, after = crowd.step(cfg.crowd_dt, robot)
    fine = chair.advance(cfg.crowd_dt)
    frac = np.arange(1, len(fine) + 1)[:, None, None] / len(fine)
    people = before[None] + frac * (after - before)[None]
    t0 = log.t[-1]
    dt = cfg.crowd_dt / len(fine)
    prev_state, prev_people = log.states[-1], log.people[-1]
    for j in range(len(fine)):
        log.t.append(round(t0 + (j + 1) * dt, 9))
        log.states.append(fine[j])
        log.people.append(people[j])
    first = _collides(
        cfg,
        world,
        np.vstack([prev_state, fine]),
        np.concatenate([prev_people[None], people]),
        crowd.radii,
    )
    if first >= 0 and cfg.stop_on_collision:
        # The run ends at the first step in contact, not at the end of the period.
        cut = len(fine) - first - 1
        if cut:
            del log.t[-cut:], log.states[-cut:], log.people[-cut:]
    return first >= 0


def _collides(
    cfg: SimConfig, world: OccupancyGrid, states: NDArray, people: NDArray, radii: NDArray
) -> int:
    """Index (into ``states[1:]``) of the first step in collision, or -1."""
    r = cfg.geometry.body_radius
    fp = cfg.geometry.footprint
    if fp is None:
        hit = disc_wall_distance(world, states[1:, :2], r + 0.1) <= r
    else:
        from crowdplan.maps.collision import FootprintChecker

        hit = ~FootprintChecker(world, fp).poses_free(states[1:, :3])
    if people.shape[1]:
        if fp is None:
            hit |= swept_people_contacts(states[:, :2], people, radii, r)[1:].any(axis=1)
        else:
            d = people_boundary_distances(states[1:, :3], people[1:], radii, r, fp)
            hit |= (d < 0).any(axis=1)
    return int(np.argmax(hit)) if hit.any() else -1


def _shortest_length(
    world: OccupancyGrid, start: NDArray, goal: NDArray, radius: float
) -> float | None:
    """The shortest path's length for the chair's body on the world without people (A*
    with shortcuts), m; None when there is none (for the metrics' ``spl``)."""
    from crowdplan.core import PlanningError
    from crowdplan.planners.base import Problem, make_planner

    problem = Problem(world, tuple(start[:2]), tuple(goal[:2]), robot_radius=radius)
    try:
        return make_planner("astar", shortcut=True).plan(problem).length
    except PlanningError:
        return None


def _at(chair: Wheelchair, goal: NDArray, tol: float) -> bool:
    return bool(np.hypot(*(chair.state[:2] - goal[:2])) <= tol)


def _length(path: NDArray | None) -> float:
    if path is None or len(path) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


def _result(
    cfg: SimConfig,
    outcome_time: tuple[str, float | None],
    world: OccupancyGrid,
    base: OccupancyGrid,
    start: NDArray,
    goal: NDArray,
    crowd: CrowdWorld,
    nav: Navigator,
    log: _Log,
) -> SimResult:
    outcome, goal_time = outcome_time
    t = np.asarray(log.t)
    states = np.asarray(log.states)
    people = np.asarray(log.people).reshape(len(t), crowd.n, 2)
    control = {k: np.asarray(v) for k, v in log.ctrl.items()}
    control["joystick"] = np.asarray(log.ctrl["joystick"], dtype=np.float64).reshape(-1, 2)
    metrics = compute_metrics(
        grid=world,
        t=t,
        states=states,
        people=people,
        people_radii=crowd.radii,
        robot_radius=cfg.geometry.body_radius,
        start=start,
        goal=goal,
        outcome=outcome,
        goal_time=goal_time,
        control_t=control["t"],
        control_states=control["state"],
        executed=control["executed"],
        statuses=list(control["status"]),
        solve_times=control["solve_time"],
        half_planes=log.half_planes,
        replans=nav.replans,
        planned_length=_length(log.paths[0][1]) if log.paths else None,
        footprint=cfg.geometry.footprint,
        limits=cfg.limits,
        shortest_length=_shortest_length(world, start, goal, cfg.geometry.body_radius),
    )
    metrics["n_people"] = crowd.n
    plan_t = np.asarray(log.planning_times, dtype=np.float64)
    for key, value in (
        ("median", np.median),
        ("p95", lambda a: np.percentile(a, 95)),
        ("max", np.max),
    ):
        metrics[f"planning_time_{key}"] = float(value(plan_t)) if plan_t.size else None
    metrics["invalid_updates"] = len(log.replan_errors)
    return SimResult(
        config=cfg,
        outcome=outcome,
        metrics=metrics,
        world=world,
        planner_map=base,
        start=start,
        goal=goal,
        t=t,
        states=states,
        people=people,
        people_radii=crowd.radii,
        control=control,
        paths=log.paths,
        frames=log.frames,
        plans=log.plans,
        density=nav.density.probabilities() if nav.density is not None else None,
        replan_errors=log.replan_errors,
    )
