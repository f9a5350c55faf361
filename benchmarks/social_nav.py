"""Social navigation in closed loop: RRTX against two baselines, in the same runs.

Issue 6, "social navigation in closed loop". Three scenarios x {5, 10, 20}
people x ``--seeds`` seeds, and in every (scenario, people, seed) run the same
crowd (same seed -> same scenario, same crowd simulator seed, same laser
noise) for three methods, all tracked by the same MPC (``WheelchairMPC``):

``rrtx``
    The RRTX replanner in (x, y, t) (:class:`crowdplan.planners.rrtx.RRTXReplanner`),
    ``update`` at 5 Hz (every control period) with the true people tracks; its
    timed path goes to the MPC with its times.
``astar_people``
    A* (with shortcutting) replanned every 0.2 s (5 Hz) on the map with every
    tracked person's disc, grown by 0.2 m, marked occupied (so the path keeps
    ``planning radius + person radius + 0.2 m`` from each centre).
``rrtstar_static``
    One OMPL RRT* plan at the start (``--rrtstar-iterations`` iterations, a cap
    rather than a time limit so runs do not depend on the machine's load), no
    replanning at all.

Scenarios (the robot drives along x; people see the robot, ORCA):

``crossing``
    :func:`crowdplan.humans.scenarios.perpendicular_crossing` in an empty
    14 x 10 m room: people cross the robot's path at right angles, back and
    forth; robot from (-5.5, 0) to (5.5, 0).
``head_on``
    :func:`crowdplan.humans.scenarios.corridor_head_on`: a 14 x 4 m corridor,
    everybody walks west against the robot, which goes from 1.5 m from the
    west end to 1.5 m from the east end (11 m).
``circle``
    :func:`crowdplan.humans.scenarios.circle_crossing` (radius 4 m) in the same
    room; robot from (-5.5, 0) to (5.5, 0), just outside the circle, so no
    person's goal is the robot's.

Per run: outcome, success, people collisions, wall collision, minimum
boundary distance to people, time in personal space (some centre within
1.2 m of the footprint), time to goal, distance from the goal at the end,
planning-call times. Per cell: successes, collisions (runs with any), median
minimum distance, median personal-space time, median time to goal
(successes), median final distance to the goal (all runs). The simulated time
limit is ``--time-limit`` s (default 60 s, about 3x the straight drive).

Runs are written to ``--json`` (atomically, after every run) and a finished
run is skipped when the file already has it, so an interrupted campaign
resumes. ``--jobs`` runs a process pool.

Usage::

    python benchmarks/social_nav.py --seeds 50 --jobs 1 --json social_nav.json
    python benchmarks/social_nav.py --seeds 2 --people 5 --scenarios circle --methods rrtx
    python benchmarks/social_nav.py --no-fallback --json social_nav_no_fallback.json
    python benchmarks/social_nav.py --fallback-radius 0.1 --fallback-person-speed none ...

Every method's MPC has its fallback QP for people, as the library's default
(``WheelchairParams.fallback_robot_radius`` 0.1 m, for people slower than
``fallback_person_speed`` 0.5 m/s); ``--fallback-radius`` and
``--fallback-person-speed`` change them (``none``: every person), ``--no-fallback``
turns it off. The campaign file records both values, and a resume with other
settings is refused (files from before the fallback became the default ran without it
unless their meta says otherwise).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from tqdm import tqdm

from crowdplan.bench.social_nav import (
    CROWDNAV_SCENARIOS,
    METHODS,
    PEOPLE,
    PEOPLE_PLANES,
    REPLAY_DATA,
    REPLAY_SCENARIOS,
    RRTX_OPTIONS,
    SCENARIOS,
    common_rows,
    other_methods,
    paired_changes,
    print_paired,
    print_table,
    replay_time_ratios,
    run_key,
    run_one,
    summarise,
)
from crowdplan.core import InvalidArgument
from crowdplan.fileio import write_json
from crowdplan.navigation import RRTX_CLOSED_LOOP
from crowdplan.tracking import WheelchairParams


def _git_head() -> str | None:
    """The repository's HEAD commit (which code made the rows), None outside git."""
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True,
            cwd=Path(__file__).parent,
        )  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        return None
    return out.stdout.strip()


def _load(path: Path | None) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """A campaign file's runs and meta (none yet: empty)."""
    if path is None or not path.exists():
        return [], {}
    doc = json.loads(path.read_text())
    return list(doc.get("runs", [])), dict(doc.get("meta", {}))


def _tracker_params(
    radius: float | None, person_speed: str | None, off: bool
) -> dict[str, float | None]:
    """The MPC's fallback settings of the options, every value explicit (the file
    records them, whatever later defaults), checked before any run."""
    if off:
        if radius is not None or person_speed is not None:
            raise SystemExit("--no-fallback contradicts the --fallback-* options")
        return {"fallback_robot_radius": None, "fallback_person_speed": None}
    default = WheelchairParams()
    speed = default.fallback_person_speed
    if person_speed is not None:
        try:
            speed = None if person_speed.lower() == "none" else float(person_speed)
        except ValueError:
            msg = f"--fallback-person-speed: not a number or 'none': {person_speed!r}"
            raise SystemExit(msg) from None
    params = {
        "fallback_robot_radius": default.fallback_robot_radius if radius is None else radius,
        "fallback_person_speed": speed,
    }
    try:
        WheelchairParams(**params)
    except InvalidArgument as err:
        raise SystemExit(f"--fallback-* options: {err}") from None
    return params


def _saved_tracker_params(meta: dict[str, Any]) -> dict[str, float | None]:
    """A campaign file's fallback settings. Before the fallback became the default the meta
    held only what differed from that era's defaults: no fallback, and every person when on."""
    saved = meta.get("tracker_params") or {}
    radius = saved.get("fallback_robot_radius")
    speed = saved.get("fallback_person_speed") if radius is not None else None
    return {"fallback_robot_radius": radius, "fallback_person_speed": speed}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=50, help="seeds per cell (0 .. N-1)")
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument(
        "--scenarios",
        nargs="+",
        default=list(SCENARIOS),
        choices=SCENARIOS + CROWDNAV_SCENARIOS + REPLAY_SCENARIOS,
        help="cells' scenarios (default the campaign's three; crowdnav_circle and "
        "crowdnav_square: CrowdNav's protocol, people blind to the chair; replay_SCENE: "
        "the ETH/UCY scene's recorded crowd, seed = episode, people ignored; empty_SCENE: "
        "the same trips with nobody)",
    )
    ap.add_argument(
        "--data",
        type=Path,
        default=REPLAY_DATA,
        help="folder of the ETH/UCY scenes for replay_* and empty_* (default "
        "tests/data/pedestrians, the test splits)",
    )
    ap.add_argument(
        "--trackers",
        nargs="+",
        default=["mpc"],
        choices=("mpc", "people"),
        help="mpc: the wheelchair MPC as the source has it (default); people: also with "
        "the people's predicted planes (WheelchairParams.people_planes), as the methods "
        "'METHOD (people planes)' beside the same runs",
    )
    ap.add_argument("--people", nargs="+", type=int, default=list(PEOPLE))
    ap.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    ap.add_argument("--jobs", type=int, default=1, help="worker processes (1: in this process)")
    ap.add_argument("--json", type=Path, help="runs and summary, written after every run; resumes")
    ap.add_argument("--time-limit", type=float, default=60.0, help="simulated seconds per run")
    ap.add_argument("--rrtstar-iterations", type=int, default=3000)
    ap.add_argument(
        "--fallback-radius",
        type=float,
        help="P's margin from people in every method's fallback QP, m "
        "(WheelchairParams.fallback_robot_radius; default: the library's, 0.1)",
    )
    ap.add_argument(
        "--fallback-person-speed",
        help="only people slower than this, m/s, give way in the fallback QP "
        "(WheelchairParams.fallback_person_speed; default: the library's, 0.5; none: everyone)",
    )
    ap.add_argument(
        "--no-fallback",
        action="store_true",
        help="every method's MPC brakes instead (fallback_robot_radius None)",
    )
    ap.add_argument(
        "--order",
        choices=("seed", "cell"),
        default="seed",
        help="seed: all cells of seed 0, then seed 1, ... (a partial campaign covers every cell)",
    )
    ap.add_argument(
        "--commit",
        help="commit the code was archived from (recorded in the meta; default: git HEAD "
        "of this file's checkout, empty when run from a git archive)",
    )
    ap.add_argument(
        "--compare",
        type=Path,
        help="run nothing: print --json's table and this campaign's, both on the runs "
        "(scenario, people, seed, method) they share, then per cell the successes --json "
        "gained and lost run by run, with a sign test",
    )
    ap.add_argument(
        "--merge",
        type=Path,
        help="run nothing: print the table of --json's runs and this campaign's runs of the "
        "methods --json lacks (a rerun of some methods beside the rest)",
    )
    args = ap.parse_args(argv)
    rows, saved_meta = _load(args.json)
    if args.merge is not None:
        merged = other_methods(rows, _load(args.merge)[0])
        mine = sorted({r["method"] for r in rows})
        theirs = sorted({r["method"] for r in merged} - set(mine))
        print(f"\n{', '.join(mine)} from {args.json}; {', '.join(theirs)} from {args.merge}\n")
        print_table(summarise(merged))
        return 0
    if args.compare is not None:
        ours, theirs = common_rows(rows, _load(args.compare)[0])
        for name, part in ((args.json, ours), (args.compare, theirs)):
            print(f"\n{name}: {len(part)} runs shared\n")
            print_table(summarise(part))
        print(f"\n{args.json} against {args.compare}, run by run\n")
        print_paired(paired_changes(ours, theirs))
        return 0
    tracker_params = _tracker_params(
        args.fallback_radius, args.fallback_person_speed, args.no_fallback
    )
    saved_params = _saved_tracker_params(saved_meta)
    if rows and saved_params != tracker_params:
        raise SystemExit(
            f"{args.json} was run with tracker parameters {saved_params}, "
            f"not {tracker_params}: resume it with the same --fallback-* options or use a new file"
        )
    done = {run_key(r) for r in rows}
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    variants = [m + (PEOPLE_PLANES if t == "people" else "") for m in args.methods
                for t in args.trackers]  # fmt: skip
    if not args.data.is_dir() and any(sc in REPLAY_SCENARIOS for sc in args.scenarios):
        raise SystemExit(f"--data {args.data}: no such folder (the ETH/UCY scenes)")
    cells = [
        (sc, n, m)
        for sc in args.scenarios
        for n in ([0] if sc in REPLAY_SCENARIOS else args.people)  # a replay brings its people
        for m in variants
    ]
    if args.order == "seed":
        todo = [(sc, n, s, m) for s in seeds for sc, n, m in cells]
    else:
        todo = [(sc, n, s, m) for sc, n, m in cells for s in seeds]
    todo = [k for k in todo if k not in done]
    meta = {
        "command": " ".join(["python", "benchmarks/social_nav.py", *(argv or sys.argv[1:])]),
        "rrtx_options": RRTX_OPTIONS,
        # The factory's closed-loop rules under the options (inf written as a string).
        "rrtx_factory": {k: repr(v) for k, v in RRTX_CLOSED_LOOP.items()},
        "commit": args.commit or _git_head(),
        "time_limit": args.time_limit,
        "rrtstar_iterations": args.rrtstar_iterations,
        "tracker_params": tracker_params,
    }

    def save() -> None:
        if args.json is not None:
            write_json(args.json, {"meta": meta, "runs": rows, "summary": summarise(rows)})

    bar = tqdm(total=len(todo), desc="social_nav", unit="run", file=sys.stderr)
    try:
        if args.jobs <= 1:
            for key in todo:
                rows.append(
                    run_one(
                        key, args.time_limit, args.rrtstar_iterations, tracker_params, args.data
                    )
                )
                save()
                bar.update()
        else:
            with ProcessPoolExecutor(args.jobs) as pool:
                futures = [
                    pool.submit(
                        run_one,
                        k,
                        args.time_limit,
                        args.rrtstar_iterations,
                        tracker_params,
                        args.data,
                    )
                    for k in todo
                ]
                for fut in as_completed(futures):
                    rows.append(fut.result())
                    save()
                    bar.update()
    finally:
        bar.close()
    print_table(summarise(rows))
    ratios = replay_time_ratios(rows)
    if ratios:  # replay_SCENE beside empty_SCENE: the time the people cost
        print(
            "\n| scene | method | episodes | arrived | within 1.25x of no people | median ratio |"
        )
        print("|---|---|---|---|---|---|")
        for c in ratios:
            med = "-" if c["median_ratio"] is None else f"{c['median_ratio']:.2f}"
            print(f"| {c['scene']} | {c['method']} | {c['episodes']} | {c['arrived']} | "
                  f"{c['within_1_25']} | {med} |")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
