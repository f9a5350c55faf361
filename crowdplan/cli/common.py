"""What every ``crowdplan`` command shares: defaults, exit codes, output and argument helpers."""

from __future__ import annotations

import argparse
import dataclasses
import logging
import sys
from pathlib import Path
from typing import Any

import numpy as np

from crowdplan.core import InvalidArgument, OutputError
from crowdplan.robots.geometry import ONE_SHOT_PLANNING_RADIUS

__all__ = [
    "DEFAULT_MAP",
    "DEFAULT_ROBOT_RADIUS",
    "EXIT_CODES",
    "NOT_ARRIVED",
    "add_command",
    "asdict",
    "check_figure_path",
    "check_outputs",
    "emit",
    "log",
    "map_files",
    "names_help",
    "pose_arg",
]

log = logging.getLogger("crowdplan")


DEFAULT_MAP = "station"


DEFAULT_ROBOT_RADIUS = ONE_SHOT_PLANNING_RADIUS  # m, the chair's body plus 5 cm


#: ``crowdplan simulate``'s exit code for a run that did not reach the goal.
NOT_ARRIVED = 3

EXIT_CODES = """\
exit codes:
  0    success
  2    command-line usage error
  3    simulate: the run did not arrive (collision or timeout; its JSON is printed)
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


def pose_arg(values: list[float], flag: str) -> np.ndarray:
    if len(values) not in (2, 3):
        raise InvalidArgument(f"{flag} takes X Y or X Y YAW, got {len(values)} numbers")
    return np.array(values, dtype=float)


def map_files(spec: str) -> set[Path]:
    """Files a map spec reads (a bundled name: its files), so outputs never overwrite them."""
    from crowdplan.core import MapNotFound
    from crowdplan.maps.bundled import bundled_map_path

    try:
        path = bundled_map_path(spec) if "/" not in spec and not Path(spec).suffix else Path(spec)
    except MapNotFound:
        path = Path(spec)
    files = {path.resolve()}
    if path.suffix in (".yaml", ".yml") and path.is_file():
        from crowdplan.maps.ros import read_map_yaml

        files.add(Path(read_map_yaml(path).image).resolve())
    return files


def check_figure_path(path: str | None, flag: str = "--plot") -> None:
    """Refuse, before any work, a picture path whose suffix matplotlib cannot write."""
    if path is None:
        return
    from matplotlib.backend_bases import FigureCanvasBase

    formats = FigureCanvasBase.get_supported_filetypes()
    suffix = Path(path).suffix.lstrip(".").lower()
    if suffix not in formats:
        raise InvalidArgument(
            f"{flag} {path}: cannot write a {suffix or 'suffix-less'} picture; "
            f"use one of {', '.join('.' + f for f in sorted(formats))}"
        )


def check_outputs(args: argparse.Namespace) -> None:
    inputs = map_files(args.map)
    for flag in ("out", "plot"):
        target = getattr(args, flag, None)
        if target is not None and Path(target).resolve() in inputs:
            raise OutputError(f"--{flag} {target} would overwrite an input file")
    check_figure_path(getattr(args, "plot", None))
    if args.out is not None and Path(args.out).suffix.lower() not in (".json", ".csv"):
        raise InvalidArgument(f"--out must end in .json or .csv, got {args.out}")


def asdict(obj: Any) -> Any:
    return dataclasses.asdict(obj) if dataclasses.is_dataclass(obj) else obj


def emit(obj: Any) -> None:
    from crowdplan.fileio import to_json

    sys.stdout.write(to_json(obj))
    sys.stdout.flush()


class names_help(str):
    """A help text whose ``%(names)s`` lists registries' names when ``--help`` prints it.

    The names come from :mod:`crowdplan.core.plugins` at that moment, so
    building the parser imports no planner and scans no plugin.
    """

    def __new__(cls, text: str, *registries: Any) -> names_help:
        obj = super().__new__(cls, text)
        obj._registries = registries
        return obj

    def __mod__(self, params: Any) -> str:
        names = [n for r in self._registries for n in r.names()]
        return str.__mod__(str.replace(self, "%(names)s", ", ".join(dict.fromkeys(names))), params)


def add_command(sub: Any, name: str, **kwargs: Any) -> argparse.ArgumentParser:
    """A subcommand's parser, with the exit-code list as its epilog (kept as written)."""
    return sub.add_parser(
        name, epilog=EXIT_CODES, formatter_class=argparse.RawDescriptionHelpFormatter, **kwargs
    )
