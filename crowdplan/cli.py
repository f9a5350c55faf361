"""The ``crowdplan`` command line.

Results go to stdout as JSON, logs to stderr. Every user mistake ends with a
one-line message and a distinct exit code (listed by ``crowdplan --help`` and
in :mod:`crowdplan.core`), never with a traceback.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from crowdplan import __version__
from crowdplan.core import CrowdplanError, InvalidArgument, OutputError

__all__ = ["main"]

log = logging.getLogger("crowdplan")

DEFAULT_MAP = "station"
DEFAULT_ROBOT_RADIUS = 0.45  # half the width of a powered wheelchair plus a margin, metres
DEMO_PEOPLE = 60  # the busy crowd whose camera counts make the demo plan's crowd layer
# The demo's closed loop: a quieter crowd of the same scenario (60 people make the loop
# minutes long and the chair timed out among them, measured), counted live by the cameras.
DEMO_LOOP_PEOPLE = 10

EXIT_CODES = """\
exit codes:
  0    success
  2    command-line usage error
  10   map file or bundled map name not found
  11   map YAML field missing, mistyped or out of range
  12   map image missing or not an image
  13   map, YAML or scenario file malformed
  14   invalid argument value
  15   output file cannot be written
  16   pedestrian dataset file malformed
  17   experiment file invalid (crowdplan bench)
  200  planning failed (other reason)
  201  unknown planner name
  203  start outside the map          204  goal outside the map
  205  start in collision             206  goal in collision
  207  planner timed out             208  no valid path
  130  interrupted
"""


def _pose_arg(values: list[float], flag: str) -> np.ndarray:
    if len(values) not in (2, 3):
        raise InvalidArgument(f"{flag} takes X Y or X Y YAW, got {len(values)} numbers")
    return np.array(values, dtype=float)


def _parse_option(text: str, config_type: type | None, planner: str) -> tuple[str, Any]:
    key, sep, raw = text.partition("=")
    if not sep or not key:
        raise InvalidArgument(f"--set expects KEY=VALUE, got {text!r}")
    if config_type is None:
        raise InvalidArgument(f"planner {planner!r} takes no options (got --set {text})")
    fields = {f.name: f for f in dataclasses.fields(config_type)}
    if key not in fields:
        raise InvalidArgument(
            f"planner {planner!r} has no option {key!r}; options: {', '.join(sorted(fields))}"
        )
    default = getattr(config_type(), key)
    try:
        if isinstance(default, bool):
            if raw.lower() not in ("true", "false", "1", "0", "yes", "no"):
                raise ValueError(raw)
            value: Any = raw.lower() in ("true", "1", "yes")
        elif isinstance(default, int):
            value = int(raw)
        elif isinstance(default, float):
            value = float(raw)
        else:
            value = raw
    except ValueError:
        raise InvalidArgument(
            f"option {key}={raw!r} is not a valid {type(default).__name__}"
        ) from None
    return key, value


def _map_files(spec: str) -> set[Path]:
    """Files a map spec reads, so outputs never overwrite them."""
    path = Path(spec)
    files = {path.resolve()}
    if path.suffix in (".yaml", ".yml") and path.is_file():
        from crowdplan.maps.ros import read_map_yaml

        files.add(Path(read_map_yaml(path).image).resolve())
    return files


def _check_outputs(args: argparse.Namespace) -> None:
    inputs = _map_files(args.map)
    for flag in ("out", "plot"):
        target = getattr(args, flag, None)
        if target is not None and Path(target).resolve() in inputs:
            raise OutputError(f"--{flag} {target} would overwrite an input file")
    if args.out is not None and Path(args.out).suffix.lower() not in (".json", ".csv"):
        raise InvalidArgument(f"--out must end in .json or .csv, got {args.out}")


def _write_path_file(path: str, result: Any, summary: dict, waypoints: np.ndarray) -> None:
    from crowdplan.fileio import write_csv, write_json

    if Path(path).suffix.lower() == ".csv":
        full = result.to_dict(include_path=True)
        write_csv(path, full["path_columns"], full["path"])
    else:
        full = {**summary, **result.to_dict(include_path=True), "waypoints": waypoints.tolist()}
        write_json(path, full)


def _plot(
    path: str,
    grid: Any,
    problem: Any,
    result: Any,
    waypoints: np.ndarray,
    crowd: np.ndarray | None = None,
    tree: Any = None,
) -> None:
    from crowdplan.plotting import plot_layer, plot_map, plot_path, plot_tree, save_figure

    title = (
        f"{Path(grid.name).name if grid.name else 'map'} | {result.stats.planner} | "
        f"length {result.length:.2f} m | radius {problem.robot_radius:g} m"
    )
    fig, ax = plot_map(grid, problem.robot_radius, problem.unknown, title=title)
    if crowd is not None:  # keep walls visible: nobody stands in them
        shown = np.where(grid.obstacle_mask(problem.unknown), 0.0, crowd)
        plot_layer(ax, grid, shown, label="crowd occupancy probability per cell")
    if tree is not None:  # under the path, which is drawn last
        plot_tree(ax, tree)
    plot_path(ax, result.positions, waypoints)
    save_figure(fig, path)


def _crowd_probabilities(args: argparse.Namespace, grid: Any) -> np.ndarray | None:
    """The crowd occupancy probability layer asked for by --crowd or --density, if any."""
    if args.density:
        return _load_density(args.density, grid)
    if not args.crowd:
        return None
    from crowdplan.costmaps.crowd_layer import CrowdLayerConfig, simulated_density

    pois = None
    if args.map == DEFAULT_MAP:
        from crowdplan.maps.station import STATION_POIS

        pois = STATION_POIS
    config = CrowdLayerConfig(people=args.people, seconds=args.crowd_seconds, seed=args.seed)
    log.info("simulating %d people for %g s to build the crowd layer", args.people, config.seconds)
    density = simulated_density(grid, config, pois)
    return density.probabilities()


def _load_density(path: str, grid: Any) -> np.ndarray:
    try:
        values = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise InvalidArgument(f"--density file not found: {path}") from None
    except (OSError, ValueError) as exc:
        raise InvalidArgument(f"--density {path} is not a .npy array: {exc}") from None
    if values.shape != grid.shape:
        raise InvalidArgument(
            f"--density {path} has shape {values.shape}; the map has {grid.shape} (rows, cols)"
        )
    if not np.all(np.isfinite(values)) or values.min() < 0 or values.max() > 1:
        raise InvalidArgument(f"--density {path}: probabilities must be finite and in [0, 1]")
    return values.astype(np.float64)


def run_plan(args: argparse.Namespace) -> int:
    _emit(_plan(args))
    return 0


def _plan(args: argparse.Namespace) -> dict[str, Any]:
    """Plan as ``crowdplan plan`` does; write ``--out``/``--plot``; return the summary."""
    from crowdplan.maps.bundled import load_map
    from crowdplan.planners import Problem, make_planner, planner_config_type

    start = _pose_arg(args.start, "--start")
    goal = _pose_arg(args.goal, "--goal")
    _check_outputs(args)
    config_type = planner_config_type(args.planner)
    options = dict(_parse_option(t, config_type, args.planner) for t in args.set or [])
    if args.shortcut:
        options["shortcut"] = True
    plot_tree = getattr(args, "plot_tree", False)  # `crowdplan demo` has no such flag
    if plot_tree:
        _check_tree_option(args, config_type)
        options["record_tree"] = True
    planner = make_planner(args.planner, **options)
    grid = load_map(args.map)
    log.info("map %s", grid)
    crowd = _crowd_probabilities(args, grid)
    cost = None
    if crowd is not None:
        from crowdplan.costmaps import PlanningCost
        from crowdplan.costmaps.crowd_layer import crowd_layer

        layer = crowd_layer(crowd, grid, args.robot_radius, args.crowd_weight)
        cost = PlanningCost(grid, [layer]).per_metre()
    problem = Problem(
        grid,
        start,
        goal,
        robot_radius=args.robot_radius,
        cost=cost,
        unknown=args.unknown,
        seed=args.seed,
        time_limit=args.time_limit,
    )
    result = planner.plan(problem)
    tree = result.stats.extra.get("tree")
    if tree is not None:
        # The tree is for the picture: keep its thousands of vertices out of
        # the JSON summary and the --out file (its size is reported instead).
        extra = {k: v for k, v in result.stats.extra.items() if k != "tree"}
        result = dataclasses.replace(result, stats=dataclasses.replace(result.stats, extra=extra))
    waypoints = result.waypoints(args.spacing)
    summary = {
        "map": args.map,
        "start": start.tolist(),
        "goal": goal.tolist(),
        "robot_radius": problem.robot_radius,
        **result.to_dict(include_path=False),
        "n_waypoints": len(waypoints),
        "waypoint_spacing": args.spacing,
    }
    if crowd is not None:
        summary["crowd"] = {
            "source": args.density or f"simulated {args.crowd}, {args.people} people",
            "weight_m_per_person": args.crowd_weight,
            "max_cell_probability": float(crowd.max()),
        }
    if tree is not None:
        summary["tree"] = {"vertices": tree.n_vertices, "edges": tree.n_edges}
    if args.out:
        _write_path_file(args.out, result, summary, waypoints)
        summary["out"] = args.out
    if args.plot:
        _plot(args.plot, grid, problem, result, waypoints, crowd, tree)
        summary["plot"] = args.plot
    log.info(
        "%s: %d poses, %.2f m, %d waypoints, %.1f ms",
        result.stats.planner,
        len(result.positions),
        result.length,
        len(waypoints),
        result.stats.time_s * 1e3,
    )
    return summary


def _check_tree_option(args: argparse.Namespace, config_type: type | None) -> None:
    """--plot-tree needs --plot and a planner that can record its tree."""
    if not args.plot:
        raise InvalidArgument(
            "--plot-tree draws the tree into the --plot picture; give --plot FILE"
        )
    fields = {f.name for f in dataclasses.fields(config_type)} if config_type else set()
    if "record_tree" not in fields:
        from crowdplan.planners import available_planners, planner_config_type

        able = [
            name
            for name in available_planners()
            if (ct := planner_config_type(name)) is not None
            and "record_tree" in {f.name for f in dataclasses.fields(ct)}
        ]
        raise InvalidArgument(
            f"planner {args.planner!r} records no tree for --plot-tree; planners that do: "
            f"{', '.join(able)}"
        )


def run_demo(args: argparse.Namespace) -> int:
    from crowdplan.maps.bundled import bundled_maps

    entry = bundled_maps()[DEFAULT_MAP]
    args.map = DEFAULT_MAP
    args.start = list(entry.demo_start)
    args.goal = list(entry.demo_goal)
    args.planner = "astar"
    args.set = None
    args.shortcut = True
    args.robot_radius = DEFAULT_ROBOT_RADIUS
    args.unknown = "occupied"
    args.seed = 0
    args.time_limit = None
    args.spacing = 1.0
    args.crowd = "random_destinations"
    args.density = None
    args.people = DEMO_PEOPLE
    args.crowd_seconds = 40.0
    args.crowd_weight = 5.0
    log.info(
        "demo: crowd-aware A* across the bundled %s map (%s) with %d simulated people",
        DEFAULT_MAP,
        entry.description,
        DEMO_PEOPLE,
    )
    summary = _plan(args)
    if not args.no_loop:
        summary["closed_loop"] = _demo_closed_loop(args)
    _emit(summary)
    return 0


#: What the demo's closed loop reports of the run's metrics.
_DEMO_LOOP_METRICS = (
    "time_to_goal",
    "path_length",
    "people_collisions",
    "wall_collision",
    "min_distance_to_people",
    "personal_space_time",
    "peak_speed",
    "peak_p_delta",
    "solve_time_median",
    "replans",
)


def demo_density_weight(crowd_weight: float, robot_radius: float, resolution: float) -> float:
    """The navigator's ``density_weight`` that prices the camera layer as the plan's crowd layer.

    The plan's layer costs ``crowd_weight`` per expected person met per metre
    (:func:`crowdplan.costmaps.crowd_layer.crowd_layer`); the navigator adds
    ``density_weight`` times the cell's occupancy probability per metre. One
    probability unit meets ``people_per_metre(1)`` people per metre, so this is
    ``crowd_weight`` times that.

    Examples
    --------
    >>> round(demo_density_weight(5.0, 0.45, 0.05), 9)  # 5 m/person, 1.5 m band, 5 cm cells
    3000.0
    """
    from crowdplan.costmaps.compose import people_per_metre
    from crowdplan.costmaps.crowd_layer import PERSON_RADIUS

    band = 2.0 * (robot_radius + PERSON_RADIUS)
    return float(crowd_weight * people_per_metre(np.ones(1), resolution**2, band)[0])


def _demo_closed_loop(args: argparse.Namespace) -> dict[str, Any]:
    """The wheelchair driving the same trip among walking people (``crowdplan simulate``).

    A* waypoints, the MPC tracker and two laser scanners, among ``DEMO_LOOP_PEOPLE``
    people of the plan's scenario (random destinations, ORCA, seed 0). The same
    5 m ceiling cameras count them every control step; the navigator's A* weighs
    their density layer as the plan weighs its layer (:func:`demo_density_weight`:
    ``--crowd-weight`` metres per person met) whenever it plans. With
    ``--plot FILE`` the run's picture goes to ``FILE``'s stem plus ``_run`` beside it.
    """
    from crowdplan.maps.bundled import load_map
    from crowdplan.navigation import NavigatorConfig
    from crowdplan.plotting import save_figure
    from crowdplan.sim import SimConfig, simulate
    from crowdplan.sim.outputs import plot_run

    resolution = load_map(DEFAULT_MAP).resolution
    weight = demo_density_weight(args.crowd_weight, args.robot_radius, resolution)
    config = SimConfig(
        map=DEFAULT_MAP,
        scenario="random_destinations",
        n_people=DEMO_LOOP_PEOPLE,
        seed=0,
        planner="astar",
        planner_options={"shortcut": True},
        tracker="mpc",
        navigator=NavigatorConfig(density_weight=weight),
        cameras=True,
    )
    log.info(
        "demo: closed loop (A* + MPC tracker) among %d walking people, counted by cameras",
        DEMO_LOOP_PEOPLE,
    )
    result = simulate(config, progress=not args.quiet)
    first = result.plans[0] if result.plans else None
    loop: dict[str, Any] = {
        "people": DEMO_LOOP_PEOPLE,
        "cameras": True,
        "density_weight": weight,
        "first_plan_crowd_cost": None if first is None else first.cost.crowd,
        "outcome": result.outcome,
        **{k: result.metrics[k] for k in _DEMO_LOOP_METRICS},
    }
    if args.plot:
        target = Path(args.plot)
        picture = target.with_name(f"{target.stem}_run{target.suffix}")
        save_figure(plot_run(result), picture)
        loop["plot"] = str(picture)
    return loop


def _pedestrian_root(flag: str | None) -> Path:
    root = Path(flag) if flag else None
    if root is None:
        env = os.environ.get("CROWDPLAN_PEDESTRIANS")
        root = Path(env) if env else None
    if root is None or not root.is_dir():
        raise InvalidArgument(
            "pedestrian data folder not found"
            + (f": {root}" if root else "")
            + "; pass --data DIR (Social-GAN layout: DIR/<scene>/{train,test}/*.txt) "
            "or set CROWDPLAN_PEDESTRIANS"
        )
    return root


def _rows_as_dicts(table: Any) -> list[dict]:
    rows = []
    for r in table.rows:
        rows.append(
            {
                "model": r.model,
                "scene": r.scene,
                "ade": r.ade,
                "fde": r.fde,
                "windows": r.num_windows,
                "trajectories": r.num_trajectories,
                "inside_1sigma": list(r.calibration.inside_1sigma),
                "inside_2sigma": list(r.calibration.inside_2sigma),
                "nll": list(r.calibration.nll),
            }
        )
    return rows


def run_predict(args: argparse.Namespace) -> int:
    from crowdplan.humans.datasets import SCENES
    from crowdplan.humans.evaluate import default_models, evaluate, format_table

    root = _pedestrian_root(args.data)
    scenes = list(SCENES) if args.scene == "all" else [args.scene]
    models = default_models()
    if args.model != "all":
        wanted = {"a": "(a)", "b": "(b)", "c": "(c)"}[args.model]
        models = {k: v for k, v in models.items() if k.startswith(wanted)}
    if args.out and Path(args.out).suffix.lower() not in (".json", ".csv"):
        raise InvalidArgument(f"--out must end in .json or .csv, got {args.out}")
    log.info("evaluating %s on %s from %s", ", ".join(models), ", ".join(scenes), root)
    table = evaluate(root, scenes, models, train_root=root if args.fit else None)
    rows = _rows_as_dicts(table)
    if args.out:
        from crowdplan.fileio import write_csv, write_json

        if Path(args.out).suffix.lower() == ".csv":
            keys = ["model", "scene", "ade", "fde", "windows", "trajectories"]
            write_csv(args.out, keys, [[r[k] for k in keys] for r in rows])
        else:
            write_json(args.out, rows)
    if args.plot:
        _plot_prediction(args, root, scenes[0], models)
    if args.json:
        _emit(rows)
    else:
        print(format_table(table))
    return 0


def _plot_prediction(args: argparse.Namespace, root: Path, scene: str, models: dict) -> None:
    """Draw the busiest test window of ``scene`` with the first selected model."""
    from crowdplan.humans.datasets import load_scene
    from crowdplan.humans.evaluate import predict_windows
    from crowdplan.plotting import plot_prediction, save_figure

    windows = load_scene(root, scene, "test")
    counts = np.bincount(windows.window)
    busiest = int(np.argmax(counts)) if args.window is None else args.window
    if not 0 <= busiest < windows.num_windows:
        raise InvalidArgument(f"--window must be in [0, {windows.num_windows - 1}], got {busiest}")
    name, model = next(iter(models.items()))
    pred = predict_windows(model, windows)
    pick = windows.window == busiest
    fig, _ = plot_prediction(
        windows.observed[:, pick],
        windows.future[:, pick],
        pred.means[:, pick],
        pred.covariances[:, pick],
        title=f"{scene} test window {busiest} ({int(pick.sum())} people): {name}",
    )
    save_figure(fig, args.plot)


def run_simulate(args: argparse.Namespace) -> int:
    from crowdplan.sim import SimConfig, simulate
    from crowdplan.sim.outputs import animate_run, write_outputs

    for flag in ("out", "animate"):
        target = getattr(args, flag)
        if target is not None and not Path(target).parent.is_dir():
            raise OutputError(f"--{flag} {target}: directory {Path(target).parent} does not exist")
    if args.animate and Path(args.animate).suffix.lower() != ".gif":
        raise InvalidArgument(
            f"--animate writes a GIF (no ffmpeg here): use .gif, got {args.animate}"
        )
    from crowdplan.navigation import NavigatorConfig, replanner_names

    nav_options: dict[str, Any] = {}
    if args.people_as_obstacles:
        nav_options.update(people_as_obstacles=True)
    if args.replan_period is not None:
        nav_options.update(replan_period=args.replan_period)
        nav_options.update(min_replan_interval=min(args.replan_period, 1.0))
    if args.no_replan:
        nav_options.update(replan_when_blocked=False, replan_period=None)
    if args.planner_iterations is not None:
        nav_options.update(planner_max_iterations=args.planner_iterations)
    # A* shortcuts by default; other planners and replanners take their own defaults.
    options: dict[str, Any] = {"shortcut": True} if args.planner == "astar" else {}
    if args.planner in replanner_names() and args.rrtx_samples is not None:
        first, per_update = args.rrtx_samples
        options.update(initial_samples=first, samples_per_update=per_update)
    config = SimConfig(
        map=None if args.map == "none" else args.map,
        scenario=None if args.scenario == "none" else args.scenario,
        n_people=args.people,
        seed=args.seed,
        crowd_simulator=args.crowd_simulator,
        start=tuple(_pose_arg(args.start, "--start")) if args.start else None,
        goal=tuple(_pose_arg(args.goal, "--goal")) if args.goal else None,
        planner=args.planner,
        planner_options=options,
        navigator=NavigatorConfig(**nav_options),
        tracker=args.tracker,
        time_limit=args.time_limit,
        record_scans=bool(args.animate or args.out),
    )
    result = simulate(config, progress=not args.quiet)
    summary = {"status": "ok", "outcome": result.outcome, "metrics": result.metrics}
    if args.out:  # a stem: STEM.json, STEM.csv, STEM.png
        paths = write_outputs(result, args.out, animate=False)
        summary["outputs"] = {k: str(v) for k, v in paths.items()}
    if args.animate:
        summary.setdefault("outputs", {})["animation"] = str(animate_run(result, args.animate))
    _emit(summary)
    return 0


def run_primitives_build(args: argparse.Namespace) -> int:
    from crowdplan.planners.primitives import (
        LatticeSpec,
        LibraryConfig,
        UnicycleModel,
        build_library,
        cache_path,
    )

    model = UnicycleModel(
        v_max=args.v_max, omega_max=args.omega_max, a_max=args.a_max, alpha_max=args.alpha_max
    )
    speeds = tuple(sorted({0.0, *args.speeds}))
    lattice = LatticeSpec(
        spacing=args.spacing, resolution=args.resolution, n_headings=16, speeds=speeds
    )
    config = LibraryConfig(model=model, lattice=lattice)
    out = Path(args.output) if args.output else cache_path(config)
    if out.suffix != ".npz":
        raise InvalidArgument(f"--output must end in .npz, got {out}")
    if not out.parent.exists():
        out.parent.mkdir(parents=True)
    start = time.perf_counter()
    library = build_library(config, progress=not args.quiet, workers=args.workers)
    library.save(out)
    _emit(
        {
            "status": "ok",
            "output": str(out),
            "primitives": library.n_primitives,
            "stored": library.n_stored,
            "build_s": time.perf_counter() - start,
            "bytes": out.stat().st_size,
            "use_with": f"crowdplan plan --planner rrtstar-mp --set library={out}",
        }
    )
    return 0


def run_bench(args: argparse.Namespace) -> int:
    from crowdplan.bench import run_bench as run_campaign_file

    report = run_campaign_file(
        args.experiment,
        args.out,
        executor=args.executor,
        workers=args.workers,
        dask_address=args.dask_address,
        restart=args.restart,
        progress=not args.quiet,
        plots=not args.no_plots,
    )
    if args.json:
        _emit(report.to_dict())
    else:
        print(report.table)
    return 0


def run_maps(args: argparse.Namespace) -> int:
    from crowdplan.maps.bundled import bundled_maps

    maps = bundled_maps()
    if args.json:
        _emit({name: _asdict(entry) for name, entry in maps.items()})
        return 0
    for name, entry in maps.items():
        width, height = entry.size_cells
        print(
            f"{name:<22} {entry.kind:<10} {width}x{height} cells at {entry.resolution:g} m  "
            f"{entry.description}\n{'':<22} source: {entry.source}; licence: {entry.licence}"
        )
    return 0


def run_planners(args: argparse.Namespace) -> int:
    from crowdplan.planners import available_planners, planner_config_type

    out = {}
    for name, summary in available_planners().items():
        config = planner_config_type(name)
        options = (
            {f.name: getattr(config(), f.name) for f in dataclasses.fields(config)}
            if config
            else {}
        )
        out[name] = {"summary": summary, "options": options}
    _emit(out)
    return 0


def _asdict(obj: Any) -> Any:
    return dataclasses.asdict(obj) if dataclasses.is_dataclass(obj) else obj


def _emit(obj: Any) -> None:
    from crowdplan.fileio import to_json

    sys.stdout.write(to_json(obj))
    sys.stdout.flush()


def _add_plan_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--map",
        required=True,
        help="bundled map name (see 'crowdplan maps'), "
        "ROS map_server YAML file, or MovingAI .map file",
    )
    p.add_argument(
        "--start",
        required=True,
        nargs="+",
        type=float,
        metavar="X",
        help="start X Y [YAW] in the map frame (m, rad)",
    )
    p.add_argument(
        "--goal",
        required=True,
        nargs="+",
        type=float,
        metavar="X",
        help="goal X Y [YAW] in the map frame (m, rad)",
    )
    p.add_argument(
        "--planner", default="astar", help="planner name (see 'crowdplan planners'); default astar"
    )
    p.add_argument(
        "--robot-radius",
        type=float,
        default=DEFAULT_ROBOT_RADIUS,
        metavar="R",
        help=f"radius of the disc bounding the robot, m (default {DEFAULT_ROBOT_RADIUS})",
    )
    p.add_argument(
        "--unknown",
        choices=("occupied", "free"),
        default="occupied",
        help="how unknown map cells are treated (default occupied)",
    )
    p.add_argument(
        "--shortcut",
        action="store_true",
        help="straighten the path by line of sight (never adds a collision)",
    )
    p.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="planner option, repeatable (see 'crowdplan planners')",
    )
    p.add_argument("--seed", type=int, default=0, help="random seed (sampling planners)")
    p.add_argument(
        "--time-limit", type=float, default=None, metavar="S", help="planning budget in seconds"
    )
    crowd = p.add_argument_group(
        "crowd cost",
        "Add the ceiling-camera crowd density to the planning cost: each expected person met "
        "(centre within the robot's radius plus 0.3 m) costs --crowd-weight metres.",
    )
    source = crowd.add_mutually_exclusive_group()
    source.add_argument(
        "--crowd",
        choices=("random_destinations",),
        help="simulate this crowd scenario on the map and count it with cameras tiling the map",
    )
    source.add_argument(
        "--density",
        metavar="FILE.npy",
        help="per-cell occupancy probabilities (rows, cols) aligned with the map, row 0 at "
        "the bottom",
    )
    crowd.add_argument("--people", type=int, default=60, help="people in the simulated crowd")
    crowd.add_argument(
        "--crowd-seconds", type=float, default=40.0, metavar="S", help="seconds of crowd observed"
    )
    crowd.add_argument(
        "--crowd-weight",
        type=float,
        default=5.0,
        metavar="W",
        help="metres of path worth avoiding one expected person (default 5)",
    )
    _add_output_arguments(p)
    p.add_argument(
        "--plot-tree",
        action="store_true",
        help="with --plot: draw the planner's tree (OMPL planner data, RRT*-MP primitives) "
        "under the path",
    )


def _add_output_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--spacing",
        type=float,
        default=1.0,
        metavar="M",
        help="waypoint spacing for the tracker, m (default 1.0)",
    )
    p.add_argument(
        "--out",
        metavar="FILE",
        help="write the path to FILE.json (summary, path, "
        "waypoints) or FILE.csv (x, y[, yaw, t] rows)",
    )
    p.add_argument(
        "--plot",
        metavar="FILE",
        help="draw map, inflation, path and waypoints to FILE (.png, .svg or .pdf)",
    )


def _add_bench_parser(sub: Any) -> None:
    p = sub.add_parser(
        "bench",
        help="run a planner-comparison campaign (OMPL benchmark logs + Planner Arena database)",
        description="Run every planner of an experiment file (TOML or YAML: maps, queries, "
        "planners, crowds, weights, budgets, repetitions) on a process pool, a Dask cluster "
        "or serially; write OMPL benchmark logs, the SQLite database Planner Arena reads, a "
        "summary table and plots. An interrupted campaign resumes where it stopped.",
        epilog=EXIT_CODES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("experiment", help="experiment file (.toml, .yaml); see examples/")
    p.add_argument("--out", default=None, help="output folder (default bench-<name>)")
    p.add_argument("--executor", choices=("process", "dask", "serial"), default="process")
    p.add_argument("--workers", type=int, default=None, help="parallel workers (default: cores)")
    p.add_argument("--dask-address", default=None, help="scheduler address of a Dask cluster")
    p.add_argument("--restart", action="store_true", help="discard finished runs and start over")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(run=run_bench)


def _add_primitives_parser(sub: Any) -> None:
    p = sub.add_parser(
        "primitives",
        help="motion-primitive libraries for rrtstar-mp and lattice-astar",
        description="Build a library of optimal motion primitives (CasADi + IPOPT) for the "
        "wheelchair's unicycle model on a state lattice; the planners take it with "
        "--set library=FILE. A default library for 0.05 m maps ships with crowdplan.",
    )
    actions = p.add_subparsers(dest="action", required=True, metavar="ACTION")
    b = actions.add_parser(
        "build",
        help="solve the primitives and write the library (versioned .npz, no pickle)",
        epilog=EXIT_CODES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    b.add_argument("--resolution", type=float, default=0.05, help="map resolution, m")
    b.add_argument(
        "--spacing",
        type=float,
        default=0.3,
        help="lattice spacing, m: an integer multiple of the resolution",
    )
    b.add_argument(
        "--speeds",
        type=float,
        nargs="+",
        default=[0.5],
        metavar="V",
        help="lattice speeds besides 0, m/s (default 0.5)",
    )
    b.add_argument("--v-max", type=float, default=0.55)
    b.add_argument("--omega-max", type=float, default=1.0)
    b.add_argument("--a-max", type=float, default=0.2)
    b.add_argument("--alpha-max", type=float, default=1.0)
    b.add_argument("--workers", type=int, default=2, help="parallel solver processes")
    b.add_argument(
        "--output",
        metavar="FILE.npz",
        help="where to write (default: the cache, $CROWDPLAN_CACHE or ~/.cache/crowdplan)",
    )
    b.set_defaults(run=run_primitives_build)


def _add_simulate_parser(sub: Any) -> None:
    p = sub.add_parser(
        "simulate",
        help="closed loop: planner + MPC tracker driving a wheelchair among simulated people",
        description="Simulate the wheelchair (unicycle with the joystick model in the loop, two "
        "270-degree laser scanners) following a planner's waypoints with a tracker, among a "
        "simulated crowd. Prints the run's metrics as JSON.",
        epilog=EXIT_CODES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--map",
        default=DEFAULT_MAP,
        help=f"map name or file (default {DEFAULT_MAP}); none for a scenario with its own map "
        "(corridor_flow, corridor_head_on)",
    )
    p.add_argument(
        "--scenario",
        default="random_destinations",
        help="crowd scenario: random_destinations, circle_crossing, square_crossing, "
        "perpendicular_crossing, corridor_flow, corridor_head_on, or none",
    )
    p.add_argument("--people", type=int, default=10, help="people in the crowd (default 10)")
    p.add_argument("--crowd-simulator", default="orca", choices=("orca", "social_force"))
    p.add_argument(
        "--planner",
        default="astar",
        help="planner name (default astar); rrtx is the RRTX replanner in (x, y, t), "
        "updated at 5 Hz with the people tracks",
    )
    p.add_argument("--tracker", default="mpc", choices=("mpc", "pure_pursuit"))
    p.add_argument(
        "--people-as-obstacles",
        action="store_true",
        help="plan with each person's disc (+0.2 m) marked occupied (the A* baseline)",
    )
    p.add_argument(
        "--replan-period",
        type=float,
        metavar="S",
        help="replan every S seconds (0.2: 5 Hz; the A* baseline)",
    )
    p.add_argument(
        "--no-replan", action="store_true", help="plan once, never replan (static baseline)"
    )
    p.add_argument(
        "--planner-iterations",
        type=int,
        metavar="N",
        help="iteration cap of each planning call (sampling planners)",
    )
    p.add_argument(
        "--rrtx-samples",
        type=int,
        nargs=2,
        metavar=("FIRST", "PER_UPDATE"),
        help="RRTX samples of the first and of each later update",
    )
    p.add_argument(
        "--start",
        nargs="+",
        type=float,
        metavar="X",
        help="X Y [YAW] (default: the map's demo start)",
    )
    p.add_argument("--goal", nargs="+", type=float, metavar="X", help="X Y [YAW]")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--time-limit",
        type=float,
        default=None,
        metavar="S",
        help="simulated seconds before a timeout",
    )
    p.add_argument(
        "--out",
        metavar="STEM",
        help="write STEM.json (metrics), STEM.csv (trajectory) and STEM.png (the run)",
    )
    p.add_argument("--animate", metavar="FILE.gif", help="write an animation of the run")
    p.set_defaults(run=run_simulate)


def _add_predict_parser(sub: Any) -> None:
    p = sub.add_parser(
        "predict",
        help="score pedestrian predictors on ETH/UCY (ADE, FDE, calibration)",
        description="Evaluate the source's linear human-motion model (at 1.2 m/s and at the "
        "observed speed) and constant velocity on the ETH/UCY test splits with the "
        "Social-GAN protocol (8 observed, 12 predicted steps of 0.4 s), beside the "
        "published Social-GAN 'Linear' row.",
        epilog=EXIT_CODES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--scene", default="all", choices=("eth", "hotel", "univ", "zara1", "zara2", "all")
    )
    p.add_argument(
        "--model",
        default="all",
        choices=("a", "b", "c", "all"),
        help="a: source model at 1.2 m/s, b: at the observed speed, c: constant velocity",
    )
    p.add_argument(
        "--data",
        metavar="DIR",
        help="ETH/UCY folder in the Social-GAN layout (default $CROWDPLAN_PEDESTRIANS)",
    )
    p.add_argument(
        "--fit",
        action="store_true",
        help="also fit the noise levels on each scene's train split and score them (slow)",
    )
    p.add_argument("--json", action="store_true", help="print rows as JSON instead of a table")
    p.add_argument("--out", metavar="FILE", help="write the rows to FILE.json or FILE.csv")
    p.add_argument(
        "--plot",
        metavar="FILE",
        help="draw one test window of the (first) scene with the (first) model's predicted "
        "means and 1-/2-sigma ellipses",
    )
    p.add_argument(
        "--window", type=int, help="window index to draw (default: the one with most people)"
    )
    p.set_defaults(run=run_predict)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="crowdplan",
        description="Motion planning for a robotic wheelchair through crowds: grid and "
        "sampling-based planners on occupancy maps, with waypoints for an MPC tracker.",
        epilog=EXIT_CODES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"crowdplan {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    parser.add_argument("-q", "--quiet", action="store_true", help="only errors on stderr")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser(
        "plan",
        help="plan a path on a map",
        epilog=EXIT_CODES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Plan a collision-free path for a disc robot from START to "
        "GOAL. Prints a JSON summary on stdout.",
    )
    _add_plan_arguments(p)
    p.set_defaults(run=run_plan)

    p = sub.add_parser(
        "demo",
        help="run the main job on the bundled default map and crowd",
        description=f"Plan across the bundled '{DEFAULT_MAP}' concourse, from its main "
        "entrance to platform 3, for a wheelchair of radius "
        f"{DEFAULT_ROBOT_RADIUS} m, with A* and the crowd-density cost of a busy hour: "
        f"{DEMO_PEOPLE} simulated people (random destinations) counted for 40 s by 5 m "
        "ceiling cameras, 5 m of detour worth avoiding one person met. Then drive the "
        "wheelchair on the same trip in closed loop (A* waypoints, the MPC tracker, two "
        f"laser scanners) at a quieter time: {DEMO_LOOP_PEOPLE} people of the same "
        "scenario walk, the same cameras count them every control step, and the loop's "
        "A* weighs their density with the same weight whenever it plans (the loop is "
        f"not run with {DEMO_PEOPLE} people: minutes long, and the chair timed out). "
        "Prints a JSON summary: the plan, and the run's outcome and metrics under "
        "'closed_loop'.",
        epilog=EXIT_CODES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _add_output_arguments(p)
    p.add_argument(
        "--no-loop",
        action="store_true",
        help="plan only; skip the closed-loop run (about a minute)",
    )
    p.set_defaults(run=run_demo)

    _add_predict_parser(sub)
    _add_simulate_parser(sub)
    _add_primitives_parser(sub)
    _add_bench_parser(sub)

    p = sub.add_parser(
        "maps", help="list the bundled maps", description="List the maps that ship with crowdplan."
    )
    p.add_argument("--json", action="store_true", help="print the list as JSON")
    p.set_defaults(run=run_maps)

    p = sub.add_parser(
        "planners",
        help="list the registered planners and their options",
        description="Print the registered planners and their options as JSON.",
    )
    p.set_defaults(run=run_planners)
    return parser


def _setup_logging(verbose: int, quiet: bool) -> None:
    level = (
        logging.ERROR
        if quiet
        else (logging.DEBUG if verbose > 1 else logging.INFO if verbose else logging.WARNING)
    )
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("crowdplan: %(levelname)s: %(message)s"))
    log.handlers[:] = [handler]
    log.setLevel(level)
    log.propagate = False


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    _setup_logging(args.verbose, args.quiet)
    try:
        return int(args.run(args))
    except CrowdplanError as exc:  # every user mistake: one line, its own exit code
        name = type(exc).__name__
        sys.stderr.write(f"crowdplan: error: {name}: {exc}\n")
        _emit({"status": "error", "error": name, "exit_code": exc.exit_code, "message": str(exc)})
        return exc.exit_code
    except KeyboardInterrupt:
        sys.stderr.write("crowdplan: interrupted\n")
        return 130


def entry() -> None:  # pragma: no cover - the console script
    """Console-script entry point: run :func:`main` and exit with its code.

    OMPL's nanobind bindings print "leaked instances" reports at interpreter
    shutdown after some planners (BIT*); they are harmless but look like
    errors, so once everything is flushed a run that loaded OMPL leaves
    without the interpreter's finalisation.
    """
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    if "ompl" in sys.modules:
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":  # pragma: no cover
    entry()
