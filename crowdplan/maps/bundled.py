"""Maps that ship inside the package, and one loader for every map a user can name.

The files live in ``crowdplan/maps/data/`` and are found with
:mod:`importlib.resources`, so they work from an installed wheel as well as from
a checkout. ``crowdplan/maps/data/SOURCES.md`` records where each one came from.

=============  =======  ==================================================
name           kind     what it is
=============  =======  ==================================================
station        drawn    railway-station concourse, 40 m x 25 m (the demo map)
building_31    real     MIT Building 31, cleaned SLAM map (MIT licence)
willow         real     Willow Garage office, raw SLAM map (BSD licence)
=============  =======  ==================================================

Examples
--------
>>> sorted(bundled_maps())
['building_31', 'station', 'willow']
>>> grid = load_map("station")
>>> grid.shape, grid.resolution
((500, 800), 0.05)
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Literal

from crowdplan.core import InvalidArgument, MapNotFound
from crowdplan.core.plugins import MAPS
from crowdplan.maps.grid import OccupancyGrid

__all__ = ["BundledMap", "MapKind", "bundled_map_path", "bundled_maps", "load_map"]

MapKind = Literal["real", "drawn", "simulation"]

_ROS_SUFFIXES = (".yaml", ".yml")
_MOVINGAI_SUFFIXES = (".map",)


@dataclass(frozen=True)
class BundledMap:
    """What the registry knows about one bundled map.

    Parameters
    ----------
    name : str
        Registry key, what ``load_map`` and ``crowdplan --map`` accept.
    file : str
        The map file inside ``crowdplan/maps/data/`` (a ROS map YAML).
    description : str
        One line.
    kind : {"real", "drawn", "simulation"}
        Recorded by a robot in a real building, drawn by hand, or from a simulator.
    source : str
        Where the file came from (repository, commit and path) or how it was made.
    licence : str
        Licence of the file.
    size_cells : (int, int)
        ``(width, height)`` in cells.
    resolution : float
        Cell edge in metres.
    origin : (float, float, float)
        Pose of the lower-left corner of the map, as in its YAML.
    demo_start, demo_goal : (float, float)
        A start and goal for demos, free and connected for a disc robot of
        radius 0.5 m with unknown cells treated as occupied.
    """

    name: str
    file: str
    description: str
    kind: MapKind
    source: str
    licence: str
    size_cells: tuple[int, int]
    resolution: float
    origin: tuple[float, float, float]
    demo_start: tuple[float, float]
    demo_goal: tuple[float, float]

    @property
    def size_m(self) -> tuple[float, float]:
        """``(width, height)`` in metres."""
        w, h = self.size_cells
        return (w * self.resolution, h * self.resolution)

    @property
    def path(self) -> Path:
        """The map file on disk."""
        return bundled_map_path(self.name)


_TURTLEBOT_APPS = "turtlebot/turtlebot_apps@4bbafc7bfdfc5888ba03b52611bdb56d86b22967"
_RACECAR = "mit-racecar/racecar_simulator@326b258ada9e54cfa142a2f1a0b27c540a408367"

for _entry in (
    BundledMap(
        name="station",
        file="station.yaml",
        description="railway-station concourse: ticket hall, barrier gates, "
        "paid concourse, platform corridor",
        kind="drawn",
        source="drawn for crowdplan as shapely geometry; regenerate with "
        "crowdplan.maps.station.write_bundled_station",
        licence="BSD-3-Clause (crowdplan)",
        size_cells=(800, 500),
        resolution=0.05,
        origin=(0.0, 0.0, 0.0),
        demo_start=(20.0, 1.5),  # STATION_POIS["entrance_main"]
        demo_goal=(27.5, 23.8),  # STATION_POIS["platform_3"]
    ),
    BundledMap(
        name="building_31",
        file="building_31.yaml",
        description="MIT Building 31: a large open hall and office corridors (cleaned SLAM map)",
        kind="real",
        source=f"{_RACECAR} maps/building_31.{{png,yaml}}",
        licence="MIT (package.xml)",
        size_cells=(693, 648),
        resolution=0.05,
        origin=(-26.0, -11.0, 0.0),
        demo_start=(4.0, -4.0),
        demo_goal=(-19.0, 17.5),
    ),
    BundledMap(
        name="willow",
        file="willow-2010-02-18-0.10.yaml",
        description="Willow Garage office, 2010-02-18: raw SLAM map with much unknown space",
        kind="real",
        source=f"{_TURTLEBOT_APPS} turtlebot_navigation/maps/willow-2010-02-18-0.10.{{pgm,yaml}}",
        licence="BSD (package.xml)",
        size_cells=(566, 608),
        resolution=0.1,
        origin=(0.0, 0.0, 0.0),
        demo_start=(34.5, 4.5),
        demo_goal=(18.5, 26.0),
    ),
):
    MAPS.register(_entry.name, _entry, summary=_entry.description)
del _entry


def bundled_maps() -> dict[str, BundledMap]:
    """The bundled maps by name (a new dict; the entries are immutable).

    Examples
    --------
    >>> bundled_maps()["station"].size_m
    (40.0, 25.0)
    """
    return {e.name: e.obj for e in MAPS.entries()}


def bundled_map_path(name: str) -> Path:
    """Path of the file of the bundled map ``name``.

    Raises
    ------
    MapNotFound
        No bundled map has that name, or its file is missing from the installation.
    """
    if name not in MAPS:
        raise MapNotFound(f"no bundled map named {name!r}; bundled maps: {_names()}")
    entry = MAPS.get(name).obj
    # Wheels install unzipped, so the resource is a real file next to its image.
    path = Path(str(resources.files("crowdplan.maps").joinpath("data", entry.file)))
    if not path.is_file():
        raise MapNotFound(f"bundled map {name!r} is missing its file {path}; reinstall crowdplan")
    return path


def load_map(spec: str | os.PathLike[str]) -> OccupancyGrid:
    """Load a bundled map by name, a ROS map YAML or a MovingAI ``.map`` file.

    Parameters
    ----------
    spec : str or path-like
        A name from :func:`bundled_maps` (bundled names win over files of the
        same name in the working directory), a path ending in ``.yaml`` /
        ``.yml`` (read with :func:`crowdplan.maps.ros.load_ros_map`) or in
        ``.map`` (read with :func:`crowdplan.maps.movingai.load_movingai_map`).

    Returns
    -------
    OccupancyGrid
        A bundled map is named after its registry name, a file after its path.

    Raises
    ------
    MapNotFound
        Not a bundled name and no such file; the message lists the bundled names.
    InvalidArgument
        A file with an extension that is neither a ROS map nor a MovingAI map.
    MapError
        Whatever the format's loader raises for a broken file.

    Examples
    --------
    >>> load_map("willow").shape
    (608, 566)
    >>> load_map("no_such_map")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    crowdplan.core.MapNotFound: no bundled map or map file 'no_such_map'; bundled maps: ...
    """
    text = os.fspath(spec)
    if text in MAPS:
        from crowdplan.maps.ros import load_ros_map

        return load_ros_map(bundled_map_path(text)).replace(name=text)
    path = Path(text).expanduser()
    suffix = path.suffix.lower()
    if suffix not in _ROS_SUFFIXES + _MOVINGAI_SUFFIXES:
        if not path.exists():
            raise MapNotFound(f"no bundled map or map file {text!r}; bundled maps: {_names()}")
        raise InvalidArgument(
            f"cannot tell the format of map file {text!r}: expected a ROS map .yaml "
            f"or a MovingAI .map (or a bundled name: {_names()})"
        )
    if not path.is_file():
        raise MapNotFound(f"map file {text!r} does not exist; bundled maps: {_names()}")
    if suffix in _ROS_SUFFIXES:
        from crowdplan.maps.ros import load_ros_map

        return load_ros_map(path)
    from crowdplan.maps.movingai import load_movingai_map

    return load_movingai_map(path)


def _names() -> str:
    return ", ".join(sorted(MAPS.names()))
