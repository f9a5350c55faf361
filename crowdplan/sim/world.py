"""The simulated world: the true map (with obstacles the planner does not know), people, cameras.

What is modelled
----------------
* **Walls.** The world is an occupancy grid: the planner's map plus optional
  axis-aligned **boxes** that the planner's map lacks (furniture, luggage,
  a cleaning trolley). A box is rasterised with the cell-centre rule, so its
  obstacle is the union of the cells whose centres lie in it; lasers and the
  collision metrics both see exactly those cell squares.
* **People** come from a crowd simulator (:func:`crowdplan.humans.make_simulator`,
  ORCA or social forces) playing a scenario (:func:`build_scenario`). Between
  two crowd steps each person moves in a straight line (exact for ORCA, whose
  step is a straight move), which is how positions at the robot's finer
  integration steps are obtained.
* **Ceiling cameras** (:func:`tile_cameras`) count the people whose centre is
  in their floor rectangle; counts are exact (no misses, no double counts).

What is not modelled
--------------------
Doors that open, moving furniture, people sitting or standing in groups,
occlusion of cameras, and any interaction of people with the boxes beyond
what their simulator knows: the crowd simulator is given the *world* grid, so
people do avoid the boxes.

Examples
--------
>>> import numpy as np
>>> from crowdplan.maps.grid import OccupancyGrid
>>> grid = OccupancyGrid(np.zeros((40, 60), np.int8), 0.1)
>>> world = add_boxes(grid, [(2.0, 1.0, 2.5, 1.5)])
>>> int(world.obstacle_mask().sum()), int(grid.obstacle_mask().sum())
(25, 0)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from crowdplan.core import InvalidArgument
from crowdplan.costmaps.density import Camera, CameraLayout
from crowdplan.humans.replay import ReplayCrowd
from crowdplan.humans.scenarios import (
    Scenario,
    make_scenario,
    scenario_names,
    scenario_takes_map,
)
from crowdplan.humans.simulation import CrowdSimulator, RobotState, make_simulator
from crowdplan.humans.state import Pedestrians
from crowdplan.maps.grid import OCCUPIED, OccupancyGrid

__all__ = [
    "Box",
    "CrowdWorld",
    "add_boxes",
    "boxes_on_path",
    "build_scenario",
    "clear_of_robot",
    "random_start_goal",
    "tile_cameras",
]

Box = tuple[float, float, float, float]  # (xmin, ymin, xmax, ymax), metres

_OPEN_SCENARIOS = ("circle_crossing", "square_crossing")
_CLEAR_OF_ROBOT = 1.0  # m kept between a person's disc and the robot's at the start


def _check_box(box: Sequence[float], i: int) -> Box:
    b = tuple(float(v) for v in box)
    if len(b) != 4 or not all(np.isfinite(b)) or not (b[0] < b[2] and b[1] < b[3]):
        raise InvalidArgument(f"box {i} must be (xmin, ymin, xmax, ymax) with min < max, got {box}")
    return b  # type: ignore[return-value]


def add_boxes(grid: OccupancyGrid, boxes: Sequence[Sequence[float]]) -> OccupancyGrid:
    """A copy of ``grid`` with the cells whose centres lie in each box occupied."""
    checked = [_check_box(b, i) for i, b in enumerate(boxes)]
    if not checked:
        return grid
    iy, ix = np.mgrid[0 : grid.height, 0 : grid.width]
    centres = grid.cell_to_world(np.column_stack([ix.ravel(), iy.ravel()]))
    inside = np.zeros(len(centres), bool)
    for x0, y0, x1, y1 in checked:
        inside |= (
            (centres[:, 0] >= x0)
            & (centres[:, 0] <= x1)
            & (centres[:, 1] >= y0)
            & (centres[:, 1] <= y1)
        )
    data = grid.data.copy()
    data[inside.reshape(grid.shape)] = OCCUPIED
    return grid.replace(data=data, name=f"{grid.name} + {len(checked)} boxes")


def boxes_on_path(
    path: ArrayLike,
    n: int,
    rng: np.random.Generator,
    *,
    size: tuple[float, float] = (0.4, 0.8),
    span: tuple[float, float] = (0.3, 0.8),
    offset: float = 0.3,
) -> list[Box]:
    """``n`` square boxes centred near a path, to block it where the planner cannot know.

    Each box centre is at a uniform arc-length fraction in ``span`` of the path,
    moved sideways by up to ``offset`` metres; its side is uniform in ``size``.
    """
    pts = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    out: list[Box] = []
    for _ in range(int(n)):
        at = rng.uniform(*span) * s[-1]
        c = np.array([np.interp(at, s, pts[:, 0]), np.interp(at, s, pts[:, 1])])
        c += rng.uniform(-offset, offset, 2)
        half = rng.uniform(*size) / 2
        out.append((c[0] - half, c[1] - half, c[0] + half, c[1] + half))
    return out


def tile_cameras(grid: OccupancyGrid, size: float = 5.0) -> CameraLayout:
    """Ceiling cameras framing ``size`` x ``size`` m squares that tile the map.

    Squares that would stick out of the map are cut at its edge; squares with
    no free cell are left out.
    """
    if not (np.isfinite(size) and size > 0):
        raise InvalidArgument(f"camera size must be > 0 m, got {size!r}")
    xmin, ymin, xmax, ymax = grid.bounds()
    outline = shapely.Polygon(
        grid.grid_to_world([[0, 0], [grid.width, 0], [grid.width, grid.height], [0, grid.height]])
    )
    free = ~grid.obstacle_mask()
    cameras = []
    for x0 in np.arange(xmin, xmax, size):
        for y0 in np.arange(ymin, ymax, size):
            area = shapely.box(x0, y0, min(x0 + size, xmax), min(y0 + size, ymax))
            area = area.intersection(outline)
            if area.is_empty or area.area <= 0 or not isinstance(area, shapely.Polygon):
                continue
            if not _any_free(grid, free, area):
                continue
            cameras.append(Camera(f"cam_{len(cameras)}", area))
    if not cameras:
        raise InvalidArgument(f"map {grid.name!r} has no free space for a camera")
    return CameraLayout(grid, tuple(cameras))


def _any_free(grid: OccupancyGrid, free: NDArray[np.bool_], area: shapely.Polygon) -> bool:
    x0, y0, x1, y1 = area.bounds
    lo = grid.world_to_cell([[x0, y0]])[0]
    hi = grid.world_to_cell([[x1, y1]])[0]
    ix0, iy0 = np.clip(np.minimum(lo, hi), 0, [grid.width - 1, grid.height - 1])
    ix1, iy1 = np.clip(np.maximum(lo, hi), 0, [grid.width - 1, grid.height - 1])
    return bool(free[iy0 : iy1 + 1, ix0 : ix1 + 1].any())


def build_scenario(
    name: str,
    n: int,
    seed: int,
    grid: OccupancyGrid | None,
    robot_start: ArrayLike | None,
    robot_goal: ArrayLike | None,
    robot_radius: float,
    *,
    map_name: str = "",
    centre: ArrayLike | None = None,
    **kwargs: Any,
) -> tuple[Scenario, OccupancyGrid | None]:
    """A crowd scenario placed in the world, and the world grid it plays on.

    What the scenario is decides where it plays, not its name:

    * a scenario generated on a caller's map
      (:func:`~crowdplan.humans.scenarios.scenario_takes_map`, e.g.
      ``random_destinations``) plays on ``grid`` (on the bundled station, between
      its points of interest; without ``grid``, on the station itself);
    * a scenario that carries its own :attr:`Scenario.grid` (``corridor_flow``,
      ``corridor_head_on``) plays on that grid: ``grid`` must be None;
    * an open-space scenario (no grid: ``circle_crossing``, ``square_crossing``,
      ``perpendicular_crossing``) is generated around the origin and moved to
      ``centre`` (default: half-way between the robot's start and goal); on a
      map, the people whose start or goal is not free for their disc are left
      out. Without a map the returned grid is None.

    Given a ``robot_start``, the people whose disc starts within 1 m of the
    robot's disc are left out (:func:`clear_of_robot`: nobody starts in contact
    with the chair), so the crowd may have fewer than ``n`` people;
    :attr:`Scenario.n` says how many.

    Raises
    ------
    InvalidArgument
        Unknown scenario name (the message lists the names), or a map for a
        scenario that brings its own.
    """
    if name not in scenario_names():
        raise InvalidArgument(
            f"no scenario named {name!r}; scenarios: {', '.join(scenario_names())}"
        )
    if grid is not None and scenario_takes_map(name):
        scenario = _on_map(name, n, seed, grid, map_name, kwargs)
    else:
        scenario = make_scenario(name, n, seed, **kwargs)
        if scenario.grid is not None:
            if grid is not None:
                raise InvalidArgument(
                    f"scenario {name!r} plays in its own map ({scenario.grid.name}): "
                    "give no map for it"
                )
            grid = scenario.grid
        else:
            scenario = _moved(scenario, centre, robot_start, robot_goal)
            if grid is not None:
                scenario = _keep(scenario, _free_people(scenario, grid), grid)
    if robot_start is not None:
        scenario = clear_of_robot(scenario, robot_start, robot_radius)
    return scenario, grid


def _on_map(
    name: str, n: int, seed: int, grid: OccupancyGrid, map_name: str, kwargs: dict[str, Any]
) -> Scenario:
    """Generate a map-taking scenario on ``grid`` (the station's points of interest on it)."""
    if map_name == "station" and kwargs.get("points_of_interest") is None:
        from crowdplan.maps.station import STATION_POIS

        kwargs = {**kwargs, "points_of_interest": STATION_POIS}
    return make_scenario(name, n, seed, grid=grid, **kwargs)


def _moved(
    scenario: Scenario,
    centre: ArrayLike | None,
    robot_start: ArrayLike | None,
    robot_goal: ArrayLike | None,
) -> Scenario:
    """An open-space scenario moved from the origin to ``centre`` (or the robot's mid-trip)."""
    if centre is not None:
        shift = np.asarray(centre, dtype=np.float64).reshape(2)
    elif robot_start is not None and robot_goal is not None:
        shift = (np.asarray(robot_start)[:2] + np.asarray(robot_goal)[:2]) / 2
    else:
        shift = np.zeros(2)
    return replace(scenario, positions=scenario.positions + shift, goals=scenario.goals + shift)


def clear_of_robot(scenario: Scenario, robot_start: ArrayLike, robot_radius: float) -> Scenario:
    """The scenario without the people whose disc starts within 1 m of the robot's disc."""
    start = np.asarray(robot_start, dtype=np.float64).reshape(-1)[:2]
    gap = np.linalg.norm(scenario.positions - start, axis=1) - scenario.radii - robot_radius
    return _keep(scenario, gap > _CLEAR_OF_ROBOT, scenario.grid)


def _free_people(scenario: Scenario, grid: OccupancyGrid) -> NDArray[np.bool_]:
    ok = np.ones(scenario.n, bool)
    for pts in (scenario.positions, scenario.goals):
        for r in np.unique(scenario.radii):
            rows = scenario.radii == r
            ok[rows] &= grid.is_free(pts[rows], float(r)) if rows.any() else True
    return ok


def _keep(scenario: Scenario, rows: NDArray[np.bool_], grid: OccupancyGrid | None) -> Scenario:
    return replace(
        scenario,
        positions=scenario.positions[rows],
        goals=scenario.goals[rows],
        speeds=scenario.speeds[rows],
        radii=scenario.radii[rows],
        grid=grid,
    )


class CrowdWorld:
    """People moving in the world, stepped at a fixed crowd period.

    A simulated crowd keeps its people; a replayed one (``replay``) has a roster whose
    members enter and leave: :attr:`positions` (N, 2) keeps a row per roster member,
    NaN while that person is not in the scene, and :attr:`people` holds those present.

    Parameters
    ----------
    scenario : Scenario or None
        The crowd; None for an empty world (or a replay).
    simulator : str
        Crowd backend name (``"orca"`` or ``"social_force"``).
    seed : int
        Seed of the simulator's generator.
    robot_visible : bool or None
        Whether people see the robot (None: the scenario's setting).
    replay : ReplayCrowd or None
        A recorded crowd to replay instead of a scenario (people who ignore the robot).
    """

    def __init__(
        self,
        scenario: Scenario | None,
        simulator: str = "orca",
        seed: int = 0,
        robot_visible: bool | None = None,
        replay: ReplayCrowd | None = None,
    ) -> None:
        if replay is not None and scenario is not None:
            raise InvalidArgument("a replayed crowd brings its own people: give no scenario")
        self.scenario = scenario
        self._sim: CrowdSimulator | None = None
        self._replay = replay
        if replay is not None:
            self.people = replay.people
            self.positions = replay.positions.copy()
            self.radii = replay.radii.copy()
            return
        if scenario is not None and scenario.n:
            self._sim = make_simulator(simulator, robot_visible=robot_visible)
            self.people = self._sim.reset(scenario, seed)
        else:
            self.people = Pedestrians.empty()
        self.positions = self.people.positions.copy()
        self.radii = self.people.radii.copy()

    @property
    def n(self) -> int:
        """Number of people (of the roster, for a replay)."""
        return int(self.positions.shape[0])

    def step(self, dt: float, robot: RobotState) -> tuple[NDArray, NDArray]:
        """Advance the crowd by ``dt``; return positions before and after (N, 2) each."""
        before = self.positions.copy()
        if self._replay is not None:
            self._replay.step(dt)
            self.people = self._replay.people
            self.positions = self._replay.positions.copy()
        elif self._sim is not None:
            self.people = self._sim.step(dt, robot)
            self.positions = self.people.positions.copy()
        return before, self.positions.copy()


def random_start_goal(
    grid: OccupancyGrid,
    radius: float,
    rng: np.random.Generator,
    min_distance: float = 5.0,
    max_distance: float = np.inf,
    tries: int = 10_000,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A random start ``(x, y, yaw)`` and goal ``(x, y)``, connected for a disc of ``radius``.

    Both are cell centres in the largest 8-connected region of cells a disc of
    ``radius`` fits in, between ``min_distance`` and ``max_distance`` apart in a
    straight line; the start's yaw is uniform.

    Raises
    ------
    InvalidArgument
        The map has no room for the disc, or no pair at such a distance was found.

    Examples
    --------
    >>> grid = OccupancyGrid(np.zeros((100, 100), np.int8), 0.1)
    >>> s, g = random_start_goal(grid, 0.5, np.random.default_rng(0), min_distance=4.0)
    >>> bool(np.hypot(*(s[:2] - g)) >= 4.0), s.shape, g.shape
    (True, (3,), (2,))
    """
    import cv2

    free = (~grid.inflated_mask(radius)).astype(np.uint8)
    count, labels = cv2.connectedComponents(free, connectivity=8)
    if count < 2:
        raise InvalidArgument(f"map {grid.name!r} has no room for a disc of radius {radius} m")
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    iy, ix = np.nonzero(labels == int(np.argmax(sizes)))
    cells = grid.cell_to_world(np.column_stack([ix, iy]))
    for _ in range(tries):
        a, b = cells[rng.integers(len(cells), size=2)]
        if min_distance <= np.hypot(*(a - b)) <= max_distance:
            return np.array([*a, rng.uniform(-np.pi, np.pi)]), b
    raise InvalidArgument(
        f"no start and goal {min_distance}-{max_distance} m apart found on map {grid.name!r}"
    )
