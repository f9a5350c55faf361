"""``crowdplan plan``: one planning query, its JSON summary, path file and picture."""

from __future__ import annotations

import argparse
import dataclasses
import types
import typing
from pathlib import Path
from typing import Any

import numpy as np

from crowdplan.cli.common import (
    DEFAULT_MAP,
    DEFAULT_ROBOT_RADIUS,
    add_command,
    check_outputs,
    emit,
    log,
    names_help,
    pose_arg,
)
from crowdplan.core import InvalidArgument
from crowdplan.core.plugins import PLANNERS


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
    kinds = _declared_kinds(config_type, key)
    if type(None) in kinds and raw.lower() == "none":
        return key, None
    for kind in (bool, int, float):
        if kind in kinds:
            try:
                return key, _parse_scalar(raw, kind)
            except ValueError:
                continue
    if str in kinds or not kinds & {bool, int, float}:
        return key, raw
    names = {bool: "bool", int: "int", float: "float", type(None): "none"}
    wanted = " or ".join(names[k] for k in names if k in kinds)
    raise InvalidArgument(f"option {key}={raw!r} is not a valid {wanted}") from None


def _parse_scalar(raw: str, kind: type) -> Any:
    if kind is bool:
        if raw.lower() not in ("true", "false", "1", "0", "yes", "no"):
            raise ValueError(raw)
        return raw.lower() in ("true", "1", "yes")
    return kind(raw)


def _declared_kinds(config_type: type, key: str) -> set[type]:
    """The value types a config field declares (``float | None`` -> {float, NoneType})."""
    try:
        annotation = typing.get_type_hints(config_type)[key]
    except Exception:  # an annotation that does not resolve: go by the default's type
        return {type(getattr(config_type(), key))}
    out: set[type] = set()
    stack = [annotation]
    while stack:
        a = stack.pop()
        origin = typing.get_origin(a)
        if origin in (typing.Union, types.UnionType):
            stack.extend(typing.get_args(a))
        elif origin is typing.Literal:
            out.update(type(v) for v in typing.get_args(a))
        elif isinstance(a, type):
            out.add(a)
        elif a is None:
            out.add(type(None))
    return out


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
    emit(plan(args))
    return 0


def plan(args: argparse.Namespace) -> dict[str, Any]:
    """Plan as ``crowdplan plan`` does; write ``--out``/``--plot``; return the summary."""
    from crowdplan.maps.bundled import load_map
    from crowdplan.planners import Problem, make_planner, planner_config_type

    start = pose_arg(args.start, "--start")
    goal = pose_arg(args.goal, "--goal")
    check_outputs(args)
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
        "--planner",
        default="astar",
        help=names_help(
            "planner: %(names)s (options: 'crowdplan planners'); default astar", PLANNERS
        ),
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
    crowd.add_argument(
        "--people", type=int, default=60, help="people in the simulated crowd (default %(default)s)"
    )
    crowd.add_argument(
        "--crowd-seconds",
        type=float,
        default=40.0,
        metavar="S",
        help="seconds of crowd the cameras observe, s (default %(default)s)",
    )
    crowd.add_argument(
        "--crowd-weight",
        type=float,
        default=5.0,
        metavar="W",
        help="metres of path worth avoiding one expected person (default 5)",
    )
    add_output_arguments(p)
    p.add_argument(
        "--plot-tree",
        action="store_true",
        help="with --plot: draw the planner's tree (OMPL planner data, RRT*-MP primitives) "
        "under the path",
    )


def add_output_arguments(p: argparse.ArgumentParser) -> None:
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


def add_parser(sub: Any) -> None:
    """Add ``plan`` to the ``crowdplan`` subcommands."""
    p = add_command(
        sub,
        "plan",
        help="plan a path on a map",
        description="Plan a collision-free path for a disc robot from START to "
        "GOAL. Prints a JSON summary on stdout.",
    )
    _add_plan_arguments(p)
    p.set_defaults(run=run_plan)
