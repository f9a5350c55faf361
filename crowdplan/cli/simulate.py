"""``crowdplan simulate``: one closed-loop run of the wheelchair among simulated people."""

from __future__ import annotations

import argparse
import functools
import sys
from pathlib import Path
from typing import Any

from crowdplan.cli.common import (
    DEFAULT_MAP,
    NOT_ARRIVED,
    add_command,
    emit,
    map_files,
    names_help,
    pose_arg,
)
from crowdplan.core import InvalidArgument, OutputError
from crowdplan.core.plugins import CROWD_SIMULATORS, PLANNERS, REPLANNERS, SCENARIOS, TRACKERS


def _check_not_inputs(args: argparse.Namespace) -> None:
    """Refuse outputs that would overwrite the map file, its image or a bundled map's files."""
    if args.map is None or str(args.map).lower() == "none":
        return
    inputs = map_files(args.map)
    outputs = [Path(args.animate)] if args.animate else []
    if args.out:  # STEM.json, STEM.csv, STEM.png (names appended, as write_outputs does)
        outputs += [Path(f"{args.out}{suffix}") for suffix in (".json", ".csv", ".png")]
    for target in outputs:
        if target.resolve() in inputs:
            flag = "--animate" if args.animate and target == Path(args.animate) else "--out"
            raise OutputError(f"{flag} would write {target}, an input of this run (the map)")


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
    _check_not_inputs(args)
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
    replanner = args.planner in replanner_names()
    rrtx_flags = (("--rrtx-samples", args.rrtx_samples), ("--rrtx-horizon", args.rrtx_horizon))
    for flag, given in rrtx_flags:
        if given is not None and not replanner:
            raise InvalidArgument(f"{flag} sets the RRTX replanner: it needs --planner rrtx")
    planner_flags = (
        ("--people-as-obstacles", args.people_as_obstacles),
        ("--replan-period", args.replan_period is not None),
        ("--no-replan", args.no_replan),
        ("--planner-iterations", args.planner_iterations is not None),
    )
    for flag, given in planner_flags:
        if given and replanner:
            raise InvalidArgument(
                f"{flag} applies to a planner, not to the replanner --planner {args.planner} "
                "(updated at its own rate)"
            )
    if args.rrtx_samples is not None:
        first, per_update = args.rrtx_samples
        options.update(initial_samples=first, samples_per_update=per_update)
    if args.rrtx_horizon is not None:
        options.update(time_horizon=args.rrtx_horizon, horizon_slack=None)
    tracker: Any = args.tracker
    if args.no_fallback:
        if args.tracker != "mpc":
            raise InvalidArgument(
                f"--no-fallback turns off the wheelchair MPC's fallback QP: it needs --tracker mpc,"
                f" got {args.tracker}"
            )
        from crowdplan.tracking import WheelchairMPC, WheelchairParams

        tracker = functools.partial(WheelchairMPC, WheelchairParams(fallback_robot_radius=None))
    common: dict[str, Any] = dict(
        seed=args.seed,
        planner=args.planner,
        planner_options=options,
        navigator=NavigatorConfig(**nav_options),
        tracker=tracker,
        time_limit=args.time_limit,
        record_scans=bool(args.animate or args.out),
    )
    if args.replay is not None:
        config = _replay_config(args, common)
    else:
        for flag, given in (("--data", args.data), ("--episode", args.episode),
                            ("--episodes", args.episodes)):  # fmt: skip
            if given is not None:
                raise InvalidArgument(f"{flag} chooses a replay episode: it needs --replay SCENE")
        config = SimConfig(
            map=None if args.map == "none" else args.map,
            scenario=None if args.scenario == "none" else args.scenario,
            n_people=args.people,
            crowd_simulator=args.crowd_simulator,
            people_see_robot=False if args.people_blind else True,
            start=tuple(pose_arg(args.start, "--start")) if args.start else None,
            goal=tuple(pose_arg(args.goal, "--goal")) if args.goal else None,
            **common,
        )
    result = simulate(config, progress=not args.quiet)
    summary: dict[str, Any] = {"status": "ok", "outcome": result.outcome, "metrics": result.metrics}
    if result.replan_errors:  # the run is valid, but the user should know why it stood
        t_first, first = result.replan_errors[0]
        warning = (
            f"{len(result.replan_errors)} replanner updates had no valid path, the first at "
            f"t = {t_first:.1f} s: {first}"
        )
        if "beyond the horizon's reach" in first:
            warning += " (--rrtx-horizon S)"
        summary["warnings"] = [warning]
        print(f"warning: {warning}", file=sys.stderr)
    if args.out:  # a stem: STEM.json, STEM.csv, STEM.png
        paths = write_outputs(result, args.out, animate=False)
        summary["outputs"] = {k: str(v) for k, v in paths.items()}
    if args.animate:
        summary.setdefault("outputs", {})["animation"] = str(animate_run(result, args.animate))
    emit(summary)
    return 0 if result.outcome == "success" else NOT_ARRIVED


def _replay_config(args: argparse.Namespace, common: dict[str, Any]) -> Any:
    """The run of ``--replay SCENE --data DIR --episode N``; the episode sets the world."""
    from crowdplan.sim.replay import replay_config

    if args.data is None:
        raise InvalidArgument(
            "--replay needs --data DIR, the folder of the ETH/UCY scenes (DIR/SCENE/test/*.txt), "
            "e.g. tests/data/pedestrians"
        )
    world_flags = (
        ("--map", args.map != DEFAULT_MAP),
        ("--scenario", args.scenario != "random_destinations"),
        ("--people", args.people != 10),
        ("--crowd-simulator", args.crowd_simulator != "orca"),
        ("--start", args.start is not None),
        ("--goal", args.goal is not None),
    )
    for flag, given in world_flags:
        if given:
            raise InvalidArgument(
                f"{flag} does not apply to --replay: the episode sets the map, the people, "
                "the start and the goal"
            )
    return replay_config(args.data, args.replay, args.episode or 0, args.episodes, **common)


def add_parser(sub: Any) -> None:
    p = add_command(
        sub,
        "simulate",
        help="closed loop: planner + MPC tracker driving a wheelchair among simulated people",
        description="Simulate the wheelchair (unicycle with the joystick model in the loop, two "
        "270-degree laser scanners) following a planner's waypoints with a tracker, among a "
        "simulated crowd. Prints the run's metrics as JSON.",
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
        help=names_help("crowd scenario: %(names)s, or none (default %(default)s)", SCENARIOS),
    )
    p.add_argument("--people", type=int, default=10, help="people in the crowd (default 10)")
    p.add_argument(
        "--people-blind",
        action="store_true",
        help="people do not see the chair and never make room for it (CrowdNav's invisible "
        "setting; default: they see it)",
    )
    p.add_argument(
        "--replay",
        metavar="SCENE",
        help="replay a recorded ETH/UCY crowd instead of a scenario: eth, hotel, univ, zara1 "
        "or zara2 (people who ignore the chair, in an open room around the tracks)",
    )
    p.add_argument(
        "--data",
        metavar="DIR",
        help="with --replay: the folder of the scenes, DIR/SCENE/test/*.txt (e.g. "
        "tests/data/pedestrians)",
    )
    p.add_argument(
        "--episode",
        type=int,
        metavar="N",
        help="with --replay: the scene's episode (default 0; 40 or more a scene)",
    )
    p.add_argument(
        "--episodes",
        metavar="FILE.json",
        help="with --replay: an episode file instead of the bundled episodes",
    )
    p.add_argument(
        "--crowd-simulator",
        default="orca",
        choices=CROWD_SIMULATORS.choices(),
        metavar="NAME",
        help="how the people walk: %(choices)s (default %(default)s)",
    )
    p.add_argument(
        "--planner",
        default="astar",
        help=names_help(
            "planner or replanner: %(names)s (default astar); rrtx is the RRTX replanner in "
            "(x, y, t), updated at 5 Hz with the people tracks",
            PLANNERS,
            REPLANNERS,
        ),
    )
    p.add_argument(
        "--tracker",
        default="mpc",
        choices=TRACKERS.choices(),
        metavar="NAME",
        help="path tracker: %(choices)s (default %(default)s)",
    )
    p.add_argument(
        "--no-fallback",
        action="store_true",
        help="the MPC brakes whenever its QP has no solution, instead of letting P's margin "
        "give way to people slower than 0.5 m/s (WheelchairParams.fallback_robot_radius None)",
    )
    p.add_argument(
        "--people-as-obstacles",
        action="store_true",
        help="plan with each person's disc (+0.2 m) marked occupied (the A* baseline; "
        "planners only)",
    )
    p.add_argument(
        "--replan-period",
        type=float,
        metavar="S",
        help="replan every S seconds (0.2: 5 Hz; the A* baseline; planners only)",
    )
    p.add_argument(
        "--no-replan",
        action="store_true",
        help="plan once, never replan (static baseline; planners only)",
    )
    p.add_argument(
        "--planner-iterations",
        type=int,
        metavar="N",
        help="iteration cap of each planning call (sampling planners; not a replanner)",
    )
    p.add_argument(
        "--rrtx-samples",
        type=int,
        nargs=2,
        metavar=("FIRST", "PER_UPDATE"),
        help="RRTX samples of the first and of each later update",
    )
    p.add_argument(
        "--rrtx-horizon",
        type=float,
        metavar="S",
        help="RRTX's time window, s (RRTXConfig.time_horizon), fixed: the goal must be "
        "reachable within it at the plan speed (RRTX_PLAN_SPEED), else the chair "
        "holds and a warning says why (default: 60 s, widened to 1.5 times the static map's "
        "shortest path at the plan speed when that is longer)",
    )
    p.add_argument(
        "--start",
        nargs="+",
        type=float,
        metavar="X",
        help="X Y [YAW] (default: the map's demo start)",
    )
    p.add_argument("--goal", nargs="+", type=float, metavar="X", help="X Y [YAW]")
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seeds the scenario, the crowd simulator and the laser noise (default %(default)s)",
    )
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
