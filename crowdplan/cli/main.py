"""The ``crowdplan`` command line.

Results go to stdout as JSON, logs to stderr. Every user mistake ends with a
one-line message and a distinct exit code (listed by ``crowdplan --help`` and
in :mod:`crowdplan.core`), never with a traceback. Each command's arguments and
work live in its own module (``crowdplan.cli.<command>``: plan, demo, predict,
simulate, primitives, bench); this module assembles the parser and runs it.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import os
import sys
from collections.abc import Sequence

from crowdplan import __version__
from crowdplan.cli.bench import add_parser as add_bench
from crowdplan.cli.common import (
    DEFAULT_MAP,
    DEFAULT_ROBOT_RADIUS,
    EXIT_CODES,
    asdict,
    emit,
    log,
)
from crowdplan.cli.demo import DEMO_LOOP_PEOPLE, DEMO_PEOPLE
from crowdplan.cli.demo import add_parser as add_demo
from crowdplan.cli.plan import add_parser as add_plan
from crowdplan.cli.predict import add_parser as add_predict
from crowdplan.cli.primitives import add_parser as add_primitives
from crowdplan.cli.simulate import add_parser as add_simulate
from crowdplan.core import CrowdplanError

__all__ = [
    "DEFAULT_MAP",
    "DEFAULT_ROBOT_RADIUS",
    "DEMO_LOOP_PEOPLE",
    "DEMO_PEOPLE",
    "build_parser",
    "main",
]

#: The commands' parser builders, in the order ``crowdplan --help`` lists them.
_COMMANDS = (add_plan, add_demo, add_predict, add_simulate, add_primitives, add_bench)


def run_maps(args: argparse.Namespace) -> int:
    from crowdplan.maps.bundled import bundled_maps

    maps = bundled_maps()
    if args.json:
        emit({name: asdict(entry) for name, entry in maps.items()})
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
    emit(out)
    return 0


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
    for add_parser in _COMMANDS:
        add_parser(sub)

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
        emit({"status": "error", "error": name, "exit_code": exc.exit_code, "message": str(exc)})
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
