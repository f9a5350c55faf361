"""``crowdplan demo``: the main job on the bundled station, the plan then the closed loop."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from crowdplan.cli.common import DEFAULT_MAP, DEFAULT_ROBOT_RADIUS, add_command, emit, log
from crowdplan.cli.plan import add_output_arguments, plan

DEMO_PEOPLE = 60  # the busy crowd whose camera counts make the demo plan's crowd layer
# The demo's closed loop: a quieter crowd of the same scenario (60 people make the loop
# minutes long and the chair timed out among them, measured), counted live by the cameras.
DEMO_LOOP_PEOPLE = 10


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
    summary = plan(args)
    if not args.no_loop:
        summary["closed_loop"] = _demo_closed_loop(args)
        if args.out and Path(args.out).suffix.lower() == ".json":
            _add_to_json(args.out, "closed_loop", summary["closed_loop"])
    emit(summary)
    return 0


def _add_to_json(path: str, key: str, value: Any) -> None:
    """Add ``key`` to the JSON object the plan wrote to ``path`` (rewritten whole)."""
    import json

    from crowdplan.fileio import write_json

    with open(path, encoding="utf-8") as f:
        data = json.load(f)
    write_json(path, {**data, key: value})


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


def _demo_closed_loop(args: argparse.Namespace) -> dict[str, Any]:
    """The wheelchair driving the same trip among walking people (``crowdplan simulate``).

    A* waypoints, the MPC tracker and two laser scanners, among ``DEMO_LOOP_PEOPLE``
    people of the plan's scenario (random destinations, ORCA, seed 0). The same
    5 m ceiling cameras count them every control step; the navigator's A* weighs
    their density layer with the plan's ``crowd_weight`` (metres of detour per
    expected person met, at the loop's planning radius) whenever it plans, and it replans when
    that cost along the path ahead rises (``replan_people_cost``). With
    ``--plot FILE`` the run's picture goes to ``FILE``'s stem plus ``_run`` beside it.
    """
    from crowdplan.navigation import NavigatorConfig
    from crowdplan.plotting import save_figure
    from crowdplan.sim import SimConfig, simulate
    from crowdplan.sim.outputs import plot_run

    config = SimConfig(
        map=DEFAULT_MAP,
        scenario="random_destinations",
        n_people=DEMO_LOOP_PEOPLE,
        seed=0,
        planner="astar",
        planner_options={"shortcut": True},
        tracker="mpc",
        # Replan when the crowd cost along the path ahead rises: a path priced once at the
        # start kept the chair at a gate among people until it timed out (measured, seed 0).
        navigator=NavigatorConfig(crowd_weight=args.crowd_weight, replan_people_cost=True),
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
        "crowd_weight": args.crowd_weight,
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


def add_parser(sub: Any) -> None:
    """Add ``demo`` to the ``crowdplan`` subcommands."""
    p = add_command(
        sub,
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
        "A* weighs their density with the same weight, replanning when it rises along "
        "the path ahead (the loop is "
        f"not run with {DEMO_PEOPLE} people: minutes long, and the chair timed out). "
        "Prints a JSON summary: the plan, and the run's outcome and metrics under "
        "'closed_loop'.",
    )
    add_output_arguments(p)
    p.add_argument(
        "--no-loop",
        action="store_true",
        help="plan only; skip the closed-loop run (minutes on a loaded machine)",
    )
    p.set_defaults(run=run_demo)
