"""Bundled maps: registry metadata, the drawn station, and load_map's dispatch and errors."""

from __future__ import annotations

import doctest
import itertools
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import shapely
from scipy import ndimage
from shapely.geometry import Point, box

import crowdplan.maps
import crowdplan.maps.bundled as bundled_module
import crowdplan.maps.station as station_module
from crowdplan.core import InvalidArgument, MapNotFound
from crowdplan.maps.bundled import bundled_map_path, bundled_maps, load_map
from crowdplan.maps.grid import OccupancyGrid
from crowdplan.maps.movingai import load_movingai_map
from crowdplan.maps.rasterize import rasterize_polygons
from crowdplan.maps.ros import load_ros_map
from crowdplan.maps.station import (
    OPEN_HALL_RADIUS,
    STATION_POIS,
    station_areas,
    station_grid,
    station_obstacles,
    write_bundled_station,
)

from .conftest import MOVINGAI_DIR, ROSMAPS_DIR

ROBOT_RADIUS = 0.5  # the largest wheelchair the demos use
DATA_DIR = Path(crowdplan.maps.__file__).resolve().parent / "data"
NAMES = sorted(bundled_maps())


def components(grid: OccupancyGrid, radius: float) -> np.ndarray:
    """Labels of the 4-connected regions where a disc of ``radius`` fits (0 = blocked)."""
    labels, _ = ndimage.label(~grid.inflated_mask(radius))
    return labels


def labels_at(grid: OccupancyGrid, labels: np.ndarray, xy) -> np.ndarray:
    cells = grid.world_to_cell(np.asarray(xy, float))
    return labels[cells[:, 1], cells[:, 0]]


@pytest.fixture(scope="module", params=["bundled", "drawn"])
def station(request) -> OccupancyGrid:
    """The bundled file and the geometry as the code draws it now (they must agree)."""
    return load_map("station") if request.param == "bundled" else station_grid()


# ----------------------------------------------------------------- registry
def test_registry_lists_a_drawn_station_and_a_real_building():
    kinds = {entry.kind for entry in bundled_maps().values()}
    assert bundled_maps()["station"].kind == "drawn" and "real" in kinds
    assert kinds <= {"real", "drawn", "simulation"}
    for name, entry in bundled_maps().items():
        assert entry.name == name and entry.description and entry.source and entry.licence


@pytest.mark.parametrize("name", NAMES)
def test_every_bundled_map_loads_with_its_listed_metadata(name):
    entry = bundled_maps()[name]
    grid = load_map(name)
    assert grid.name == name
    assert (grid.width, grid.height) == entry.size_cells
    assert grid.resolution == entry.resolution
    assert grid.origin == entry.origin
    assert grid.size_m == pytest.approx(entry.size_m)
    # the registry's numbers are the file's own, read independently of the loader
    header = entry.path.read_text()
    assert float(re.search(r"resolution:\s*([\d.]+)", header).group(1)) == entry.resolution


@pytest.mark.parametrize("name", NAMES)
def test_bundled_files_live_in_the_package_data_folder(name):
    path = bundled_map_path(name)
    assert path.parent == DATA_DIR and path.is_file()
    assert bundled_maps()[name].path == path


@pytest.mark.parametrize("name", NAMES)
def test_demo_start_and_goal_are_free_and_connected_for_the_robot(name):
    entry = bundled_maps()[name]
    grid = load_map(name)
    ends = [entry.demo_start, entry.demo_goal]
    assert grid.is_free(ends, radius=ROBOT_RADIUS).all()
    start, goal = labels_at(grid, components(grid, ROBOT_RADIUS), ends)
    assert start == goal != 0
    assert np.hypot(*np.subtract(entry.demo_start, entry.demo_goal)) > 20  # a real trip


def test_sources_file_records_every_real_map():
    text = (DATA_DIR / "SOURCES.md").read_text()
    for entry in bundled_maps().values():
        assert f"`{entry.name}`" in text
        if entry.kind == "real":
            commit = re.search(r"@([0-9a-f]{40})", entry.source).group(1)
            assert commit in text and entry.file.removesuffix(".yaml") in text
            assert entry.licence.split()[0] in text


def test_real_maps_are_byte_copies_of_the_shared_data(shared_data_dir):
    copied = 0
    for entry in bundled_maps().values():
        if entry.kind != "real":
            continue
        for path in DATA_DIR.glob(f"{Path(entry.file).stem}.*"):
            assert path.read_bytes() == (shared_data_dir / "rosmaps" / path.name).read_bytes()
            copied += 1
    assert copied >= 2


# ------------------------------------------------------------------ station
def test_regenerating_the_station_gives_the_bundled_files_byte_for_byte(tmp_path):
    yaml_path = write_bundled_station(tmp_path)
    assert yaml_path == tmp_path / "station.yaml"
    for name in ("station.yaml", "station.pgm"):
        assert (tmp_path / name).read_bytes() == (DATA_DIR / name).read_bytes(), name
    assert load_ros_map(yaml_path) == station_grid()


def test_station_grid_is_the_bundled_grid():
    bundled = load_map("station")
    assert bundled == station_grid()
    assert set(np.unique(bundled.data)) == {0, 100}


def test_every_point_of_interest_is_free_and_all_are_connected(station):
    pois = list(STATION_POIS.values())
    xy = [p.xy for p in pois]
    assert station.is_free(xy, radius=ROBOT_RADIUS).all(), [
        p.name for p, ok in zip(pois, station.is_free(xy, ROBOT_RADIUS), strict=True) if not ok
    ]
    labels = labels_at(station, components(station, ROBOT_RADIUS), xy)
    for (a, la), (b, lb) in itertools.combinations(zip(pois, labels, strict=True), 2):
        assert la == lb != 0, f"{a.name} and {b.name} are not connected"


def test_points_of_interest_cover_what_scenarios_need():
    kinds = [p.kind for p in STATION_POIS.values()]
    assert kinds.count("entrance") >= 3 and kinds.count("platform") >= 2
    assert {"ticket_hall", "paid_concourse", "gate_west", "gate_east"} <= set(STATION_POIS)
    assert all(name == p.name for name, p in STATION_POIS.items())
    with pytest.raises(TypeError):
        STATION_POIS["new"] = STATION_POIS["cafe"]  # read-only


def test_points_of_interest_lie_in_their_areas():
    areas = station_areas()
    where = {
        "ticket_hall": ["entrance_main", "ticket_hall", "ticket_machines", "shops"],
        "paid_concourse": ["paid_concourse", "cafe", "toilets"],
        "platform_corridor": ["platform_1", "platform_2", "platform_3", "platform_4"],
    }
    for area, names in where.items():
        for name in names:
            assert areas[area].contains(Point(STATION_POIS[name].xy)), (area, name)
    for a, b in itertools.combinations(areas.values(), 2):
        assert a.intersection(b).area == 0


def test_open_hall_is_clear_for_circle_crossing(station):
    centre = STATION_POIS["ticket_hall"].xy
    obstacles = shapely.union_all(list(station_obstacles().values()))
    assert obstacles.distance(Point(centre)) >= OPEN_HALL_RADIUS
    ix, iy = np.meshgrid(np.arange(station.width), np.arange(station.height))
    xy = station.cell_to_world(np.stack([ix.ravel(), iy.ravel()], axis=1))
    inside = np.hypot(*(xy - centre).T) <= OPEN_HALL_RADIUS
    assert inside.sum() > 0.9 * np.pi * OPEN_HALL_RADIUS**2 / station.resolution**2
    assert (station.data.ravel()[inside] == 0).all()


def test_barrier_is_crossed_by_robots_only_through_the_wide_lanes():
    hall, concourse = STATION_POIS["ticket_hall"].xy, STATION_POIS["paid_concourse"].xy
    lanes = station_module.gate_lane_middles()
    wide = [lanes["gates_west"][-1], lanes["gates_east"][0]]
    assert [STATION_POIS["gate_west"].x, STATION_POIS["gate_east"].x] == wide
    plugs = [box(x - 0.8, 11.0, x + 0.8, 13.5) for x in wide]
    plugged = rasterize_polygons(
        [*station_obstacles().values(), *plugs], bounds=(0, 0, 40, 25), resolution=0.05
    )
    # a pedestrian (radius 0.25 m) still gets through the 0.6 m lanes, the robot does not
    walker = labels_at(plugged, components(plugged, 0.25), [hall, concourse])
    robot = labels_at(plugged, components(plugged, ROBOT_RADIUS), [hall, concourse])
    assert walker[0] == walker[1] != 0
    assert robot[0] != robot[1]


def test_platform_corridor_is_at_least_2_2_m_clear_end_to_end(station):
    ends = [STATION_POIS["platform_1"].xy, STATION_POIS["platform_4"].xy]
    wide = labels_at(station, components(station, 1.1), ends)
    assert wide[0] == wide[1] != 0
    # ... and no wider than 4 m: a disc of 2.05 m fits nowhere in it
    corridor = station_areas()["platform_corridor"]
    assert corridor.buffer(-2.05).is_empty


def test_straight_edges_sit_on_the_cell_lattice():
    # Without the round pillars every obstacle is a union of whole cells, so
    # the rasterised area equals the drawn area exactly.
    boxes = [g for name, g in station_obstacles().items() if not name.startswith("pillar")]
    grid = rasterize_polygons(boxes, bounds=(0, 0, 40, 25), resolution=0.05)
    drawn = shapely.union_all(boxes).intersection(box(0, 0, 40, 25)).area
    assert grid.counts()["occupied"] * 0.05**2 == pytest.approx(drawn, abs=1e-6)
    touch = rasterize_polygons(boxes, bounds=(0, 0, 40, 25), resolution=0.05, rule="touch")
    assert touch.counts()["occupied"] > grid.counts()["occupied"]  # edges on grid lines


def test_station_at_another_resolution():
    coarse = station_grid(resolution=0.1)
    assert coarse.shape == (250, 400)
    assert coarse.is_free([p.xy for p in STATION_POIS.values()], radius=ROBOT_RADIUS).all()


# ----------------------------------------------------------------- load_map
def test_load_map_reads_ros_yaml_and_movingai_files(tmp_path):
    ros = load_map(ROSMAPS_DIR / "depot.yaml")
    assert ros == load_ros_map(ROSMAPS_DIR / "depot.yaml")
    movingai = load_map(str(MOVINGAI_DIR / "16room_000.map"))
    assert movingai == load_movingai_map(MOVINGAI_DIR / "16room_000.map")
    for name in ("depot.pgm", "depot.yaml"):
        shutil.copy(ROSMAPS_DIR / name, tmp_path / name)
    (tmp_path / "depot.yaml").rename(tmp_path / "depot.YML")
    assert load_map(tmp_path / "depot.YML") == ros


def test_unknown_name_lists_the_bundled_maps():
    with pytest.raises(MapNotFound) as info:
        load_map("stasion")
    assert all(name in str(info.value) for name in NAMES) and "stasion" in str(info.value)
    assert info.value.exit_code == 10
    with pytest.raises(MapNotFound, match="station"):
        bundled_map_path("stasion")


@pytest.mark.parametrize("missing", ["nowhere/office.yaml", "office.map"])
def test_missing_file_raises_map_not_found_with_the_names(tmp_path, missing):
    with pytest.raises(MapNotFound) as info:
        load_map(tmp_path / missing)
    assert missing.split("/")[-1] in str(info.value)
    assert all(name in str(info.value) for name in NAMES)


def test_unsupported_extension_is_an_invalid_argument(tmp_path):
    image = tmp_path / "depot.pgm"
    shutil.copy(ROSMAPS_DIR / "depot.pgm", image)
    with pytest.raises(InvalidArgument, match=r"\.yaml"):
        load_map(image)
    with pytest.raises(InvalidArgument):
        load_map(tmp_path)  # a directory is not a map either


def test_docstring_examples_run():
    for module in (bundled_module, station_module):
        result = doctest.testmod(module)
        assert result.attempted > 0 and result.failed == 0, module.__name__
