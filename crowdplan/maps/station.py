"""A drawn railway-station concourse: the default map of crowdplan's demos.

The station is 40 m x 25 m, drawn as shapely geometry in metres (map frame,
origin at the lower-left outer corner, x east, y north) and rasterised with the
``"centre"`` rule at 0.05 m; every coordinate is a multiple of 0.05 m, so the
grid holds exactly the drawn rectangles.  From south to north::

    y 25.0 +--------------[P2]------------------[P3]-----------+
           P1               platform corridor (3.2 m)             P4
      21.5 | toilets |   | staff room  |   | lifts, plant |   | office
      18.5 |---------+ W +-------------+ C +--------------+ E +------
           |          paid concourse: pillars, benches        | cafe |
      13.0 |   ........|gates W|..............|gates E|......   |      |
      12.3 |shops|===== fence ================ fence =====|ticket office
           |     | kiosk     o    ticket hall (open)   o  |machines |
       5.0 |-----+           o                         o  +---------|
           |  [west door]     bench [ main door ] bench     [east door]
       0.0 +----------------------------------------------------------+
           x 0                                                       40

The ticket barrier is crossed only through two gate arrays, each with one
1.5 m lane a wheelchair fits through; a disc of radius :data:`OPEN_HALL_RADIUS`
around the ``ticket_hall`` point is free, for circle-crossing crowds.
Openings reach the map's edge, where pedestrians enter and leave.  The points
of interest in :data:`STATION_POIS` are all connected for a disc robot of radius
0.5 m (checked by the tests).  Every area's size and contents:
``docs/design/maps.md``, "The station".

Regenerate the bundled files with ``python -m crowdplan.maps.station``.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Literal

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Point, Polygon, box
from shapely.geometry.base import BaseGeometry

from crowdplan.maps.grid import OccupancyGrid
from crowdplan.maps.rasterize import rasterize_polygons

__all__ = [
    "HEIGHT_M",
    "OPEN_HALL_RADIUS",
    "RESOLUTION",
    "STATION_NAME",
    "STATION_POIS",
    "WIDTH_M",
    "PointOfInterest",
    "station_areas",
    "station_free_space",
    "station_grid",
    "station_obstacles",
    "write_bundled_station",
]

STATION_NAME = "station"
WIDTH_M = 40.0
HEIGHT_M = 25.0
RESOLUTION = 0.05
WALL = 0.3  # outer wall thickness

# Levels (y, metres) that separate the areas, south to north.
SHOP_FRONT_BOTTOM = 5.0  # south end of the shops and the ticket office
BARRIER_Y0, BARRIER_Y1 = 11.5, 13.0  # depth of the gate cabinets
FENCE_Y0, FENCE_Y1 = 12.1, 12.3  # the glass fence of the barrier line
SERVICE_Y0, SERVICE_Y1 = 18.5, 21.5  # service row; the concourse ends at SERVICE_Y0
CORRIDOR_Y0, CORRIDOR_Y1 = SERVICE_Y1, HEIGHT_M - WALL  # platform corridor

# Columns (x, metres).
SHOPS_X1 = 5.0  # east face of the shops along the west wall
TICKET_OFFICE_X0 = 35.0  # west face of the ticket office, cafe and station office

PILLAR_RADIUS = 0.4
PILLAR_QUAD_SEGS = 8  # 32-gon pillars
GATE_CABINET_W = 0.25
GATE_LANE_W = 0.6  # a pedestrian gate lane
WIDE_LANE_W = 1.5  # the accessible lane: a 0.5 m robot needs more than 1 m

#: Radius (m) of the obstacle-free disc around the ``ticket_hall`` point.
OPEN_HALL_RADIUS = 5.5

# Openings in the outer wall: (x0, x1) on the south/north walls, (y0, y1) on the ends.
WEST_DOOR = (1.5, 4.0)
MAIN_DOOR = (17.0, 23.0)
MAIN_DOOR_MULLION = (19.8, 20.2)
EAST_DOOR = (36.0, 38.5)
PLATFORM_2_STAIRS = (11.0, 14.0)
PLATFORM_3_STAIRS = (26.0, 29.0)
CORRIDOR_ENDS = (CORRIDOR_Y0, CORRIDOR_Y1)  # platforms 1 (west) and 4 (east)

# Gate arrays: x of the west edge of the first cabinet and the lane widths, west to east.
GATES_WEST = (9.3, (GATE_LANE_W,) * 4 + (WIDE_LANE_W,))
GATES_EAST = (25.3, (WIDE_LANE_W,) + (GATE_LANE_W,) * 4)


@dataclass(frozen=True)
class PointOfInterest:
    """A named place in a map that scenarios use as a start, goal or spawn point.

    Parameters
    ----------
    name : str
        Key in the map's table of points.
    x, y : float
        Position in the map frame, metres; free for a robot of radius 0.5 m.
    kind : {"entrance", "platform", "hall", "gate", "service"}
        What kind of place it is.
    description : str
        One line for people.

    Examples
    --------
    >>> STATION_POIS["entrance_main"].xy
    array([20. ,  1.5])
    """

    name: str
    x: float
    y: float
    kind: Literal["entrance", "platform", "hall", "gate", "service"]
    description: str

    @property
    def xy(self) -> NDArray[np.float64]:
        """The position as an array ``(2,)``."""
        return np.array([self.x, self.y])


def _poi(name: str, x: float, y: float, kind: str, description: str) -> PointOfInterest:
    return PointOfInterest(name, x, y, kind, description)  # type: ignore[arg-type]


#: The station's points of interest, by name (read-only).
STATION_POIS: Mapping[str, PointOfInterest] = MappingProxyType(
    {
        p.name: p
        for p in (
            _poi("entrance_west", 2.75, 1.5, "entrance", "inside the west street door"),
            _poi("entrance_main", 20.0, 1.5, "entrance", "inside the main street door"),
            _poi("entrance_east", 37.25, 1.5, "entrance", "inside the east street door"),
            _poi("ticket_hall", 20.0, 6.0, "hall", "centre of the open ticket hall"),
            _poi("ticket_machines", 33.2, 8.5, "service", "in front of the ticket machines"),
            _poi("coffee_kiosk", 7.5, 9.0, "service", "north side of the coffee kiosk"),
            _poi("shops", 6.2, 10.5, "service", "in front of the shops on the west wall"),
            _poi("gate_west", 13.7, 12.2, "gate", "middle of the wide lane of the west gates"),
            _poi("gate_east", 26.3, 12.2, "gate", "middle of the wide lane of the east gates"),
            _poi("paid_concourse", 20.0, 17.3, "hall", "paid concourse, below the centre passage"),
            _poi("cafe", 33.7, 15.75, "service", "in front of the cafe"),
            _poi("toilets", 3.0, 17.5, "service", "in front of the toilets"),
            _poi("platform_1", 1.5, 23.1, "platform", "west end of the platform corridor"),
            _poi("platform_2", 12.5, 23.8, "platform", "foot of the platform 2 stairs"),
            _poi("platform_3", 27.5, 23.8, "platform", "foot of the platform 3 stairs"),
            _poi("platform_4", 38.5, 23.1, "platform", "east end of the platform corridor"),
        )
    }
)


# ------------------------------------------------------------------ drawing
def _pillar(x: float, y: float) -> Polygon:
    return Point(x, y).buffer(PILLAR_RADIUS, quad_segs=PILLAR_QUAD_SEGS)


def outer_walls() -> dict[str, BaseGeometry]:
    """The outer wall with its street doors and platform openings cut out."""
    wall = box(0, 0, WIDTH_M, HEIGHT_M).difference(box(WALL, WALL, WIDTH_M - WALL, HEIGHT_M - WALL))
    # Cutters overshoot the wall by 0.1 m so no sliver is left at the edge.
    south = [WEST_DOOR, MAIN_DOOR, EAST_DOOR]
    north = [PLATFORM_2_STAIRS, PLATFORM_3_STAIRS]
    y0, y1 = CORRIDOR_ENDS
    cutters = [box(x0, -0.1, x1, WALL + 0.1) for x0, x1 in south]
    cutters += [box(x0, HEIGHT_M - WALL - 0.1, x1, HEIGHT_M + 0.1) for x0, x1 in north]
    cutters += [box(-0.1, y0, WALL + 0.1, y1), box(WIDTH_M - WALL - 0.1, y0, WIDTH_M + 0.1, y1)]
    wall = wall.difference(shapely.union_all(cutters))
    return {
        "outer_wall": wall,
        "main_door_mullion": box(MAIN_DOOR_MULLION[0], 0, MAIN_DOOR_MULLION[1], WALL),
    }


def ticket_hall() -> dict[str, BaseGeometry]:
    """Shops, ticket office and machines, kiosk, pillars and benches of the unpaid hall."""
    top = FENCE_Y1  # shops and office reach the fence, leaving no nook behind it
    return {
        "shop_newsagent": box(WALL, SHOP_FRONT_BOTTOM, SHOPS_X1, 8.6),
        "shop_bakery": box(WALL, 8.6, SHOPS_X1, top),
        "ticket_office": box(TICKET_OFFICE_X0, SHOP_FRONT_BOTTOM, WIDTH_M - WALL, top),
        "ticket_machines": box(34.2, 6.0, TICKET_OFFICE_X0, 11.0),
        "coffee_kiosk": box(6.5, 6.0, 8.5, 8.0),
        "pillar_hall_sw": _pillar(10.5, 3.5),
        "pillar_hall_nw": _pillar(10.5, 8.5),
        "pillar_hall_se": _pillar(29.5, 3.5),
        "pillar_hall_ne": _pillar(29.5, 8.5),
        "bench_hall_west": box(11.0, WALL, 13.0, 0.8),
        "bench_hall_east": box(27.0, WALL, 29.0, 0.8),
    }


def _gate_array(x0: float, lanes: tuple[float, ...]) -> tuple[list[Polygon], list[float]]:
    """Cabinets of one gate array and the x of each lane's middle."""
    cabinets, middles, x = [], [], x0
    for lane in (*lanes, None):
        # Rounding keeps every edge on the 0.05 m lattice despite float sums.
        x1 = round(x + GATE_CABINET_W, 6)
        cabinets.append(box(x, BARRIER_Y0, x1, BARRIER_Y1))
        if lane is not None:
            middles.append(round(x1 + lane / 2, 6))
            x = round(x1 + lane, 6)
    return cabinets, middles


def ticket_barrier() -> dict[str, BaseGeometry]:
    """The fence from the shops to the ticket office and the two gate arrays."""
    west, _ = _gate_array(*GATES_WEST)
    east, _ = _gate_array(*GATES_EAST)
    west_x1, east_x0 = west[-1].bounds[2], east[0].bounds[0]
    fence = [
        box(SHOPS_X1, FENCE_Y0, west[0].bounds[0], FENCE_Y1),
        box(west_x1, FENCE_Y0, east_x0, FENCE_Y1),
        box(east[-1].bounds[2], FENCE_Y0, TICKET_OFFICE_X0, FENCE_Y1),
    ]
    return {
        "barrier_fence": shapely.union_all(fence),
        "gates_west": shapely.union_all(west),
        "gates_east": shapely.union_all(east),
    }


def paid_concourse() -> dict[str, BaseGeometry]:
    """Pillars, benches and the cafe of the paid side."""
    y = 15.75  # the pillar line, halfway across the concourse
    return {
        **{f"pillar_concourse_{i}": _pillar(x, y) for i, x in enumerate((8, 16, 24, 32), 1)},
        **{
            f"bench_concourse_{i}": box(x - 0.9, y - 0.25, x + 0.9, y + 0.25)
            for i, x in enumerate((12, 20, 28), 1)
        },
        "cafe": box(TICKET_OFFICE_X0, FENCE_Y1, WIDTH_M - WALL, SERVICE_Y0),
    }


def service_row() -> dict[str, BaseGeometry]:
    """Rooms between the concourse and the platform corridor; the gaps are 3 m passages."""
    y0, y1 = SERVICE_Y0, SERVICE_Y1
    return {
        "toilets": box(WALL, y0, 4.5, y1),
        "staff_room": box(7.5, y0, 18.5, y1),
        "lifts_and_plant": box(21.5, y0, 32.0, y1),
        "station_office": box(TICKET_OFFICE_X0, y0, WIDTH_M - WALL, y1),
    }


def platform_corridor() -> dict[str, BaseGeometry]:
    """Furniture of the platform corridor (the corridor is what the walls leave)."""
    return {
        "vending_machines": box(15.0, CORRIDOR_Y0, 17.0, CORRIDOR_Y0 + 0.7),
        "bench_corridor": box(33.0, CORRIDOR_Y1 - 0.5, 35.0, CORRIDOR_Y1),
    }


def station_obstacles() -> dict[str, BaseGeometry]:
    """Every obstacle of the station, by name, as shapely geometry in metres.

    Examples
    --------
    >>> obstacles = station_obstacles()
    >>> obstacles["cafe"].bounds
    (35.0, 12.3, 39.7, 18.5)
    """
    return {
        **outer_walls(),
        **ticket_hall(),
        **ticket_barrier(),
        **paid_concourse(),
        **service_row(),
        **platform_corridor(),
    }


def station_free_space() -> BaseGeometry:
    """The walkable floor: the map rectangle minus every obstacle."""
    obstacles = shapely.union_all(list(station_obstacles().values()))
    return box(0, 0, WIDTH_M, HEIGHT_M).difference(obstacles)


def station_areas() -> dict[str, BaseGeometry]:
    """Walkable floor of each area, for sampling spawn points and random destinations.

    Examples
    --------
    >>> round(station_areas()["platform_corridor"].area, 1)
    127.4
    """
    free = station_free_space()
    zones = {
        "ticket_hall": box(0, 0, WIDTH_M, FENCE_Y0),
        "paid_concourse": box(0, FENCE_Y1, WIDTH_M, SERVICE_Y0),
        "platform_corridor": box(0, CORRIDOR_Y0, WIDTH_M, HEIGHT_M),
    }
    return {name: free.intersection(zone) for name, zone in zones.items()}


def gate_lane_middles() -> dict[str, list[float]]:
    """x of the middle of every gate lane, west to east, per gate array."""
    return {"gates_west": _gate_array(*GATES_WEST)[1], "gates_east": _gate_array(*GATES_EAST)[1]}


# ------------------------------------------------------------------- output
def station_grid(resolution: float = RESOLUTION) -> OccupancyGrid:
    """Rasterise the station (``"centre"`` rule) into a 0 / 100 occupancy grid.

    Parameters
    ----------
    resolution : float
        Cell edge in metres; the bundled map uses 0.05.

    Examples
    --------
    >>> grid = station_grid()
    >>> grid.shape, grid.resolution, grid.origin
    ((500, 800), 0.05, (0.0, 0.0, 0.0))
    >>> bool(grid.is_free(STATION_POIS["entrance_main"].xy, radius=0.5)[0])
    True
    """
    return rasterize_polygons(
        list(station_obstacles().values()),
        bounds=(0.0, 0.0, WIDTH_M, HEIGHT_M),
        resolution=resolution,
        rule="centre",
        name=STATION_NAME,
    )


def write_bundled_station(out_dir: str | Path) -> Path:
    """Write ``station.yaml`` and ``station.pgm`` (ROS map_server, trinary) into ``out_dir``.

    Returns the path of the YAML file. The bundled copy lives in
    ``crowdplan/maps/data/``; regenerate it with ``python -m crowdplan.maps.station``.
    """
    from crowdplan.maps.ros import save_ros_map

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    yaml_path = out / f"{STATION_NAME}.yaml"
    save_ros_map(station_grid(), yaml_path, image_format="pgm")
    return yaml_path


def main(argv: list[str] | None = None) -> int:
    """``python -m crowdplan.maps.station [OUT_DIR]``: regenerate the bundled files."""
    args = sys.argv[1:] if argv is None else argv
    out_dir = Path(args[0]) if args else Path(__file__).resolve().parent / "data"
    print(write_bundled_station(out_dir))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
