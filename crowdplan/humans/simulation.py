"""Reactive crowd simulation behind one interface, for closed-loop tests.

A :class:`CrowdSimulator` plays a :class:`~crowdplan.humans.scenarios.Scenario`:
``reset(scenario, seed)`` places the people, each ``step(dt, robot)`` moves them
by ``dt`` seconds and returns their new :class:`~crowdplan.humans.state.Pedestrians`
(ids ``0 .. N-1`` in scenario order).  Two backends are registered
(:func:`make_simulator`): ``"orca"`` (:class:`~crowdplan.humans.orca.OrcaSimulator`,
ORCA through ``pyrvo``, the maintained RVO2 binding) and ``"social_force"``
(:class:`~crowdplan.humans.social_force.SocialForceSimulator`, Helbing & Molnár
social forces in numpy).

The base class gives both backends the same behaviour: preferred velocities
towards each person's goal, slowed near it, and the scenario's destination
policy on arrival (``"stop"``, ``"swap"``, ``"random"``); routing round walls by
cached navigation fields in ``"random"`` scenarios on a map; a robot
(:class:`RobotState`) that people react to only when it is visible; every
random choice drawn from a generator made from ``seed``, so a run is a function
of (scenario, seed, robot inputs); an empty crowd is valid.
:func:`obstacle_polygons` turns the grid's obstacle mask into polygons for
ORCA.  Each rule in full: ``docs/design/crowd-simulation.md``.

Examples
--------
>>> from crowdplan.humans.scenarios import circle_crossing
>>> sim = make_simulator("orca")
>>> people = sim.reset(circle_crossing(5, radius=3.0, seed=0), seed=0)
>>> for _ in range(10):
...     people = sim.step(0.1)
>>> len(people), round(sim.time, 6)
(5, 1.0)
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import cv2
import numpy as np
import shapely
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from shapely.geometry import LineString, Point, Polygon
from shapely.geometry.polygon import orient

from crowdplan.core import InvalidArgument
from crowdplan.core.plugins import CROWD_SIMULATORS
from crowdplan.humans.scenarios import Scenario
from crowdplan.humans.state import Pedestrians
from crowdplan.maps.grid import OccupancyGrid

__all__ = [
    "ARRIVE_TIME",
    "CrowdSimulator",
    "RobotState",
    "make_simulator",
    "min_pairwise_gap",
    "obstacle_polygons",
    "simulator_names",
]

#: People slow down to ``distance / ARRIVE_TIME`` near their goal, s.
ARRIVE_TIME: float = 0.5
_ROUTING_CELL = 0.2  # target edge of the navigation-field cells, m


# ------------------------------------------------------------------ robot
@dataclass(frozen=True, eq=False)
class RobotState:
    """Where the robot is, as people would see it.

    Parameters
    ----------
    position : array_like, shape (2,)
        Centre of the robot's disc, m.
    velocity : array_like, shape (2,)
        Velocity, m/s.
    radius : float
        Disc radius, m, > 0 (a wheelchair: about 0.5 m).

    Examples
    --------
    >>> RobotState([1.0, 2.0], [0.5, 0.0], 0.5).position.tolist()
    [1.0, 2.0]
    """

    position: NDArray[np.float64]
    velocity: NDArray[np.float64]
    radius: float = 0.5

    def __post_init__(self) -> None:
        for name in ("position", "velocity"):
            a = np.array(getattr(self, name), dtype=float, copy=True)
            if a.shape != (2,) or not np.isfinite(a).all():
                raise InvalidArgument(f"robot {name} must be 2 finite numbers, got {a.tolist()}")
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        r = float(self.radius)
        if not (np.isfinite(r) and r > 0):
            raise InvalidArgument(f"robot radius must be finite and > 0, got {self.radius!r}")
        object.__setattr__(self, "radius", r)


# ------------------------------------------------------------- the interface
class CrowdSimulator(ABC):
    """A crowd that moves in closed loop with a robot (see the module notes).

    Subclasses implement :meth:`_start` (build the backend for a scenario) and
    :meth:`_advance` (move everybody by ``dt`` given preferred velocities and
    the robot if people see it). Goals, routing, visibility and the clock
    live here, so both backends play a scenario the same way.

    Parameters
    ----------
    robot_visible : bool or None
        Override the scenario's ``robot_visible``; ``None`` follows the scenario.
    """

    name: ClassVar[str] = ""

    def __init__(self, *, robot_visible: bool | None = None) -> None:
        self._visible_override = None if robot_visible is None else bool(robot_visible)
        self._scenario: Scenario | None = None

    # ------------------------------------------------------------ public
    def reset(self, scenario: Scenario, seed: int = 0) -> Pedestrians:
        """Place the scenario's people at rest at their starts; the clock goes to 0.

        Raises
        ------
        InvalidArgument
            ``scenario`` is not a :class:`Scenario` or ``seed`` is not an integer >= 0.
        """
        if not isinstance(scenario, Scenario):
            raise InvalidArgument(f"scenario must be a Scenario, got {type(scenario).__name__}")
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise InvalidArgument(f"seed must be an integer >= 0, got {seed!r}")
        self._scenario = scenario
        self._rng = np.random.default_rng(seed)
        self._time = 0.0
        self._goals = scenario.goals.copy()
        self._origins = scenario.positions.copy()
        self._arrivals = np.zeros(scenario.n, np.int64)
        self._dest = _nearest(scenario.destinations, self._goals)
        self._router = (
            _Router(scenario)
            if scenario.grid is not None and scenario.destination_policy == "random"
            else None
        )
        self._positions = scenario.positions.copy()
        self._velocities = np.zeros_like(self._positions)
        self._start(scenario, self._rng)
        return self.state

    def step(self, dt: float, robot: RobotState | None = None) -> Pedestrians:
        """Advance the crowd by ``dt`` seconds and return the new state.

        Parameters
        ----------
        dt : float
            Time step, s, > 0.
        robot : RobotState or None
            The robot during this step; ignored unless :attr:`robot_visible`.

        Raises
        ------
        InvalidArgument
            Before :meth:`reset`, on a bad ``dt`` or a ``robot`` that is not a
            :class:`RobotState`.
        """
        scenario = self._require_reset()
        dt = float(dt)
        if not (np.isfinite(dt) and dt > 0):
            raise InvalidArgument(f"dt must be a finite number of seconds > 0, got {dt!r}")
        if robot is not None and not isinstance(robot, RobotState):
            raise InvalidArgument(f"robot must be a RobotState or None, got {type(robot).__name__}")
        seen = robot if self.robot_visible else None
        if scenario.n:
            preferred = self.preferred_velocities()
            positions, velocities = self._advance(dt, preferred, seen)
            self._positions, self._velocities = positions, velocities
        self._time += dt
        self._update_goals()
        return self.state

    @property
    def state(self) -> Pedestrians:
        """The people now (a new immutable snapshot)."""
        scenario = self._require_reset()
        return Pedestrians(np.arange(scenario.n), self._positions, self._velocities, scenario.radii)

    @property
    def time(self) -> float:
        """Simulated seconds since :meth:`reset`."""
        self._require_reset()
        return self._time

    @property
    def scenario(self) -> Scenario:
        """The scenario being played."""
        return self._require_reset()

    @property
    def goals(self) -> NDArray[np.float64]:
        """Current goal of each person (a copy), shape (N, 2)."""
        self._require_reset()
        return self._goals.copy()

    @property
    def arrivals(self) -> NDArray[np.int64]:
        """How many times each person has reached a goal since :meth:`reset` (a copy)."""
        self._require_reset()
        return self._arrivals.copy()

    @property
    def robot_visible(self) -> bool:
        """Whether people see the robot in this run."""
        scenario = self._require_reset()
        return scenario.robot_visible if self._visible_override is None else self._visible_override

    def preferred_velocities(self) -> NDArray[np.float64]:
        """Velocity each person would like now: towards the goal, arriving gently (N, 2)."""
        scenario = self._require_reset()
        to_goal = self._goals - self._positions
        dist = np.hypot(to_goal[:, 0], to_goal[:, 1])
        direction = np.divide(
            to_goal, dist[:, None], out=np.zeros_like(to_goal), where=dist[:, None] > 0
        )
        if self._router is not None:
            direction = self._router.directions(self._positions, self._dest, direction)
        speed = np.minimum(scenario.speeds, dist / ARRIVE_TIME)
        return direction * speed[:, None]

    # ------------------------------------------------------- for backends
    @abstractmethod
    def _start(self, scenario: Scenario, rng: np.random.Generator) -> None:
        """Build the backend's state for ``scenario`` (people at rest at their starts)."""

    @abstractmethod
    def _advance(
        self, dt: float, preferred: NDArray[np.float64], robot: RobotState | None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Move the ``N >= 1`` people by ``dt``; return new (positions, velocities)."""

    # ------------------------------------------------------------- private
    def _require_reset(self) -> Scenario:
        if self._scenario is None:
            raise InvalidArgument(
                f"{type(self).__name__} has no scenario yet: call reset(scenario, seed) first"
            )
        return self._scenario

    def _update_goals(self) -> None:
        scenario = self._require_reset()
        if scenario.n == 0:
            return
        dist = np.hypot(*(self._goals - self._positions).T)
        arrived = dist <= scenario.goal_tolerance
        policy = scenario.destination_policy
        if policy == "stop":
            # Count the first arrival only: standing at the goal is not arriving again.
            self._arrivals[arrived & (self._arrivals == 0)] = 1
            return
        idx = np.flatnonzero(arrived)
        self._arrivals[idx] += 1
        if policy == "swap":
            self._goals[idx], self._origins[idx] = self._origins[idx], self._goals[idx].copy()
        else:
            k = len(scenario.destinations)
            # A draw from the k - 1 others: add 1..k-1 to the current index, modulo k.
            self._dest[idx] = (self._dest[idx] + self._rng.integers(1, k, idx.size)) % k
            self._goals[idx] = scenario.destinations[self._dest[idx]]


def _nearest(candidates: NDArray, points: NDArray) -> NDArray[np.int64]:
    if len(candidates) == 0 or len(points) == 0:
        return np.zeros(len(points), np.int64)
    d = np.linalg.norm(points[:, None, :] - candidates[None, :, :], axis=2)
    return np.argmin(d, axis=1)


# ------------------------------------------------------------------ routing
_NEIGHBOURS = np.array([(dx, dy) for dy in (-1, 0, 1) for dx in (-1, 0, 1) if dx or dy])


class _Router:
    """Navigation fields to a scenario's destinations on a coarse walkable grid."""

    def __init__(self, scenario: Scenario) -> None:
        grid = scenario.grid
        assert grid is not None
        self.grid = grid
        self.factor = max(1, round(_ROUTING_CELL / grid.resolution))
        self.cell = self.factor * grid.resolution
        fine = ~grid.inflated_mask(float(scenario.radii.max()))
        blocks = _blocks(fine, self.factor)
        self.any_free = blocks.any(axis=(2, 3))  # for routing: keep narrow passages
        self.all_free = blocks.all(axis=(2, 3))  # for line of sight: be strict
        self.destinations = scenario.destinations
        self.tolerance = scenario.goal_tolerance
        self.graph = _grid_graph(self.any_free, self.cell)
        self.fields: dict[int, NDArray[np.float64]] = {}

    def _coarse(self, xy: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        uv = np.floor(self.grid.world_to_grid(xy.reshape(-1, 2)) / self.factor).astype(np.int64)
        h, w = self.any_free.shape
        inside = (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
        return np.clip(uv[:, 0], 0, w - 1), np.clip(uv[:, 1], 0, h - 1), inside

    def _field(self, k: int) -> NDArray[np.float64]:
        if k not in self.fields:
            self.fields[k] = _direction_field(self._distances(k), self.cell)
        return self.fields[k]

    def _distances(self, k: int) -> NDArray[np.float64]:
        h, w = self.any_free.shape
        cy, cx = np.mgrid[0:h, 0:w]
        centres = self.grid.grid_to_world(np.column_stack([cx.ravel(), cy.ravel()]) * self.factor)
        centres += self.cell / 2
        near = np.hypot(*(centres - self.destinations[k]).T) <= max(self.tolerance, self.cell)
        sources = np.flatnonzero(near & self.any_free.ravel())
        if sources.size == 0:
            raise InvalidArgument(f"destination {self.destinations[k].tolist()} is not walkable")
        dist = dijkstra(self.graph, directed=False, indices=sources, min_only=True)
        return dist.reshape(h, w)

    def directions(self, positions: NDArray, dest: NDArray, straight: NDArray) -> NDArray:
        """Field directions, or ``straight`` where the goal is in sight or the field is flat."""
        out = straight.copy()
        visible = self._in_sight(positions, self.destinations[dest])
        ix, iy, inside = self._coarse(positions)
        for k in np.unique(dest[~visible & inside]):
            rows = np.flatnonzero((dest == k) & ~visible & inside)
            d = self._field(int(k))[iy[rows], ix[rows]]
            ok = np.hypot(d[:, 0], d[:, 1]) > 0
            out[rows[ok]] = d[ok]
        return out

    def _in_sight(self, a: NDArray, b: NDArray) -> NDArray[np.bool_]:
        length = np.hypot(*(b - a).T)
        samples = int(np.ceil(length.max(initial=0.0) / (self.cell / 2))) + 2
        t = np.linspace(0.0, 1.0, samples)
        pts = a[:, None, :] + t[None, :, None] * (b - a)[:, None, :]
        ix, iy, inside = self._coarse(pts)
        clear = (self.all_free[iy, ix] & inside).reshape(len(a), samples)
        return clear.all(axis=1)


def _blocks(mask: NDArray[np.bool_], f: int) -> NDArray[np.bool_]:
    """(Hc, Wc, f, f) view of ``mask`` padded with False to a multiple of ``f``."""
    h, w = mask.shape
    hc, wc = -(-h // f), -(-w // f)
    padded = np.zeros((hc * f, wc * f), bool)
    padded[:h, :w] = mask
    return padded.reshape(hc, f, wc, f).transpose(0, 2, 1, 3)


def _grid_graph(free: NDArray[np.bool_], cell: float) -> coo_matrix:
    """8-connected graph of the free cells; diagonals may not cut a blocked corner."""
    h, w = free.shape
    index = np.arange(h * w).reshape(h, w)
    rows, cols, weights = [], [], []
    for dx, dy in ((1, 0), (0, 1), (1, 1), (1, -1)):
        y0, y1 = max(0, -dy), h - max(0, dy)
        a = (slice(y0, y1), slice(0, w - dx))
        b = (slice(y0 + dy, y1 + dy), slice(dx, w))
        ok = free[a] & free[b]
        if dx and dy:
            ok &= (
                free[slice(y0, y1), slice(dx, w)] & free[slice(y0 + dy, y1 + dy), slice(0, w - dx)]
            )
        rows.append(index[a][ok])
        cols.append(index[b][ok])
        weights.append(np.full(int(ok.sum()), cell * np.hypot(dx, dy)))
    r, c, v = (np.concatenate(x) for x in (rows, cols, weights))
    return coo_matrix((v, (r, c)), shape=(h * w, h * w)).tocsr()


def _direction_field(dist: NDArray[np.float64], cell: float) -> NDArray[np.float64]:
    """Unit downhill direction per cell: neighbour directions weighted by the drop in distance.

    Cells off the field (blocked or unreachable) point to their nearest reachable
    neighbour, so a person squeezed against a wall still knows the way.
    """
    h, w = dist.shape
    padded = np.pad(dist, 1, constant_values=np.inf)
    acc = np.zeros((h, w, 2))
    best = np.full((h, w), np.inf)
    best_dir = np.zeros((h, w, 2))
    for dx, dy in _NEIGHBOURS:
        step = np.hypot(dx, dy)
        nb = padded[1 + dy : 1 + dy + h, 1 + dx : 1 + dx + w]
        with np.errstate(invalid="ignore"):
            drop = np.where(np.isfinite(nb), (dist - nb) / step, 0.0)
        drop = np.nan_to_num(np.maximum(drop, 0.0), posinf=0.0)
        acc += drop[..., None] * (np.array([dx, dy]) / step)
        closer = nb < best
        best = np.where(closer, nb, best)
        best_dir[closer] = np.array([dx, dy]) / step
    off = ~np.isfinite(dist)
    acc[off] = best_dir[off]
    norm = np.hypot(acc[..., 0], acc[..., 1])
    return np.divide(acc, norm[..., None], out=np.zeros_like(acc), where=norm[..., None] > 0)


# ------------------------------------------------------------------ obstacles
def obstacle_polygons(
    grid: OccupancyGrid, simplify: float | None = None
) -> list[NDArray[np.float64]]:
    """Obstacle outlines of a grid as polygons in world metres, wound for RVO2.

    The obstacle mask's outlines are traced with OpenCV (``findContours``,
    two-level hierarchy), simplified with ``approxPolyDP`` to ``simplify``
    metres (default half a cell), and grown by ``simplify + res / sqrt(2)`` so
    that each polygon covers every obstacle *cell square* (contours run through
    cell centres; the extra ``res / sqrt(2) - res / 2`` covers corners of
    diagonal staircases). The result is therefore conservative by at most about
    ``0.7 res + simplify``. Overlapping outlines are merged.

    Winding follows RVO2's ``addObstacle``: an obstacle's outline is
    counter-clockwise and the outline of free space enclosed by an obstacle
    (a room inside walls) is clockwise, so the obstacle is always on the left
    of each edge.

    Returns
    -------
    list of ndarray, shape (k, 2)
        Vertices of each ring, not closed (first != last), ``k >= 3``.

    Examples
    --------
    >>> data = np.zeros((20, 20), np.int8); data[5:10, 5:10] = 100
    >>> [ring] = obstacle_polygons(OccupancyGrid(data, 0.1))
    >>> ring = Polygon(ring)
    >>> ring.exterior.is_ccw, ring.covers(Polygon.from_bounds(0.5, 0.5, 1.0, 1.0))
    (True, True)
    """
    res = grid.resolution
    eps = 0.5 * res if simplify is None else float(simplify)
    if not (np.isfinite(eps) and eps >= 0):
        raise InvalidArgument(f"simplify must be a finite distance >= 0, got {simplify!r}")
    mask = grid.obstacle_mask().astype(np.uint8)
    contours, hierarchy = cv2.findContours(mask, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        return []
    parts = []
    for i, contour in enumerate(contours):
        if hierarchy[0, i, 3] != -1:
            continue  # a hole: added with its parent below
        shell = _world_ring(grid, contour, eps)
        holes = [
            _world_ring(grid, contours[j], eps)
            for j in range(len(contours))
            if hierarchy[0, j, 3] == i
        ]
        parts.append(_as_geometry(shell, holes))
    grown = shapely.union_all(
        [p.buffer(eps + res / np.sqrt(2), join_style="mitre", cap_style="square") for p in parts]
    )
    rings = []
    for poly in getattr(grown, "geoms", [grown]):
        poly = orient(poly, sign=1.0)  # exterior counter-clockwise, holes clockwise
        for ring in (poly.exterior, *poly.interiors):
            pts = np.asarray(shapely.remove_repeated_points(ring, 1e-9).coords)[:-1]
            if len(pts) >= 3:
                rings.append(pts)
    return rings


def _world_ring(grid: OccupancyGrid, contour: NDArray, eps: float) -> NDArray[np.float64]:
    # findContours works on (col, row) = (ix, iy) pixel centres.
    approx = cv2.approxPolyDP(contour, eps / grid.resolution, closed=True)
    return grid.cell_to_world(approx.reshape(-1, 2))


def _as_geometry(shell: NDArray, holes: list[NDArray]) -> shapely.Geometry:
    """A valid shapely geometry for a traced outline (1-cell spurs become lines or points)."""
    if len(shell) == 1:
        return Point(shell[0])
    if len(shell) == 2:
        return LineString(shell)
    poly = Polygon(shell, [h for h in holes if len(h) >= 3])
    return (
        poly
        if poly.is_valid
        else shapely.make_valid(poly).union(LineString(np.vstack([shell, shell[:1]])))
    )


# ------------------------------------------------------------------ metrics
def min_pairwise_gap(people: Pedestrians) -> float:
    """Smallest ``distance - r_i - r_j`` over all pairs (``inf`` below two people), m.

    Negative means two discs overlap.

    Examples
    --------
    >>> min_pairwise_gap(Pedestrians([0, 1], [[0, 0], [1, 0]], [[0, 0], [0, 0]], 0.3))
    0.4
    """
    n = len(people)
    if n < 2:
        return float("inf")
    i, j = np.triu_indices(n, 1)
    d = np.hypot(*(people.positions[i] - people.positions[j]).T)
    return float(np.round((d - people.radii[i] - people.radii[j]).min(), 12))


# ------------------------------------------------------------------ registry
def simulator_names() -> list[str]:
    """Names :func:`make_simulator` accepts (:data:`crowdplan.core.plugins.CROWD_SIMULATORS`)."""
    return CROWD_SIMULATORS.names()


def make_simulator(name: str, config: Any = None, **kwargs: Any) -> CrowdSimulator:
    """A crowd simulator by name.

    Parameters
    ----------
    name : {"orca", "social_force"}
        The backend.
    config : OrcaConfig or SocialForceConfig, optional
        The backend's parameters (defaults documented on each config class).
    **kwargs
        Passed to the simulator, e.g. ``robot_visible=True``.

    Raises
    ------
    InvalidArgument
        Unknown name (the message lists the names).

    Examples
    --------
    >>> type(make_simulator("social_force")).__name__
    'SocialForceSimulator'
    >>> make_simulator("boids")
    Traceback (most recent call last):
    ...
    crowdplan.core.InvalidArgument: no crowd simulator named 'boids'; simulators: orca, social_force
    """
    return CROWD_SIMULATORS.make(name, config, **kwargs)
