"""Crowd scenarios: who starts where, walks where, how fast, on which map.

A :class:`Scenario` is pure data; a :class:`~crowdplan.humans.simulation.CrowdSimulator`
plays it.  The generators follow CrowdNav's definitions (``vita-epfl/CrowdNav``,
``crowd_sim/envs/crowd_sim.py``): human radius 0.3 m, preferred speed 1 m/s, a
discomfort gap of 0.2 m kept between people when they are placed, and the robot
invisible to people by default (a deliberately hard setting for a planner).

==========================  ======================================  ==========
name                        what it is                              on arrival
==========================  ======================================  ==========
``circle_crossing``         start near a circle, goal opposite      stop
``square_crossing``         start in one half of a square, goal     stop
                            in the other half
``corridor_flow``           two opposing streams in a walled        swap
                            corridor (bidirectional flow)
``corridor_head_on``        everybody walks west in a walled        stop
                            corridor, against a robot heading east
``perpendicular_crossing``  people cross the x axis along y,        swap
                            back and forth
``random_destinations``     walk between random destinations on     random
                            a map (the bundled station by default)
==========================  ======================================  ==========

On arrival ``"stop"`` stays, ``"swap"`` walks back to the start, ``"random"``
draws another destination.  Every generator owns a generator made from its
``seed`` (same arguments, same scenario); positions are rejection-sampled at
least ``margin`` apart, and a request that does not fit raises
:class:`~crowdplan.core.InvalidArgument`.  Details:
``docs/design/crowd-simulation.md``.

Examples
--------
>>> sc = circle_crossing(6, radius=4.0, seed=1)
>>> sc.n, sc.destination_policy, sc.robot_visible
(6, 'stop', False)
>>> bool(np.allclose(sc.goals, -sc.positions))
True
>>> sorted(scenario_names())  # doctest: +NORMALIZE_WHITESPACE
['circle_crossing', 'corridor_flow', 'corridor_head_on', 'perpendicular_crossing',
 'random_destinations', 'square_crossing']
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from crowdplan.core import InvalidArgument
from crowdplan.core.fields import one_of, validate
from crowdplan.core.plugins import SCENARIOS
from crowdplan.maps.grid import OCCUPIED, OccupancyGrid

__all__ = [
    "DEFAULT_MARGIN",
    "DEFAULT_SPEED",
    "DestinationPolicy",
    "Scenario",
    "circle_crossing",
    "corridor_flow",
    "corridor_head_on",
    "make_scenario",
    "perpendicular_crossing",
    "random_destinations",
    "scenario_brings_map",
    "scenario_names",
    "scenario_takes_map",
    "square_crossing",
]

DestinationPolicy = Literal["stop", "swap", "random"]

#: Preferred walking speed, m/s (CrowdNav's ``v_pref``).
DEFAULT_SPEED: float = 1.0
#: Gap kept between discs when people and goals are placed, m (CrowdNav's ``discomfort_dist``).
DEFAULT_MARGIN: float = 0.2
_PERSON_RADIUS = 0.3  # CrowdNav's human radius; same as humans.state.DEFAULT_RADIUS
_WALL = 0.2  # wall thickness of the generated corridor, m
_GOAL_DEPTH = 2.0  # corridor goals spread over this length before the end wall, m
_CORRIDOR_RESOLUTION = 0.05
_TRIES_PER_PERSON = 2000


def _readonly(a: NDArray) -> NDArray:
    a.setflags(write=False)
    return a


def _points(name: str, value: ArrayLike, n: int | None = None) -> NDArray[np.float64]:
    a = np.array(value, dtype=float, copy=True)
    if a.size == 0:
        a = a.reshape(0, 2)
    if a.ndim != 2 or a.shape[1] != 2 or (n is not None and a.shape[0] != n):
        want = "(N, 2)" if n is None else f"({n}, 2)"
        raise InvalidArgument(f"scenario {name} must have shape {want}, got {a.shape}")
    if not np.isfinite(a).all():
        rows = np.flatnonzero(~np.isfinite(a).all(axis=1))
        raise InvalidArgument(f"scenario {name} has NaN or inf in rows {rows[:10].tolist()}")
    return _readonly(a)


def _positive(name: str, value: ArrayLike, n: int) -> NDArray[np.float64]:
    a = np.array(np.broadcast_to(np.asarray(value, dtype=float), (n,)), copy=True)
    if not (np.isfinite(a) & (a > 0)).all():
        raise InvalidArgument(f"scenario {name} must be finite and > 0, got {a[:10].tolist()}")
    return _readonly(a)


@dataclass(frozen=True, eq=False)
class Scenario:
    """Initial state and intentions of a crowd; immutable, arrays read-only.

    Parameters
    ----------
    name : str
        What generated it (used in reports).
    positions : array_like, shape (N, 2)
        Start positions of the disc centres, m.
    goals : array_like, shape (N, 2)
        First goal of each person, m.
    speeds : array_like, shape (N,), or float
        Preferred walking speeds, m/s, > 0.
    radii : array_like, shape (N,), or float
        Disc radii, m, > 0.
    grid : OccupancyGrid or None
        Static obstacles; ``None`` is open space.
    robot_visible : bool
        Whether people see (and avoid) the robot. CrowdNav's default is ``False``.
    destination_policy : {"stop", "swap", "random"}
        What happens on arrival (module notes).
    destinations : array_like, shape (K, 2)
        Candidate destinations of the ``"random"`` policy (``K >= 2``); empty otherwise.
    goal_tolerance : float
        A person has arrived within this distance of its goal, m, > 0.

    Raises
    ------
    InvalidArgument
        On a wrong shape, NaN/inf, a radius or speed <= 0, an unknown policy,
        a ``"random"`` policy with fewer than two destinations, or a start,
        goal or destination inside an obstacle of ``grid``.

    Examples
    --------
    >>> sc = Scenario("pair", positions=[[0, 0], [4, 0]], goals=[[4, 0], [0, 0]])
    >>> sc.n, sc.radii.tolist(), sc.speeds.tolist()
    (2, [0.3, 0.3], [1.0, 1.0])
    >>> Scenario("bad", positions=[[0, 0]], goals=[[1, 0]], radii=-1.0)
    Traceback (most recent call last):
    ...
    crowdplan.core.InvalidArgument: scenario radii must be finite and > 0, got [-1.0]
    """

    name: str
    positions: NDArray[np.float64]
    goals: NDArray[np.float64]
    speeds: NDArray[np.float64] | float = DEFAULT_SPEED
    radii: NDArray[np.float64] | float = _PERSON_RADIUS
    grid: OccupancyGrid | None = None
    robot_visible: bool = False
    destination_policy: DestinationPolicy = one_of(DestinationPolicy, default="stop")
    destinations: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)))
    goal_tolerance: float = 0.3

    def __post_init__(self) -> None:
        positions = _points("positions", self.positions)
        n = positions.shape[0]
        set_ = object.__setattr__
        set_(self, "positions", positions)
        set_(self, "goals", _points("goals", self.goals, n))
        set_(self, "speeds", _positive("speeds", self.speeds, n))
        set_(self, "radii", _positive("radii", self.radii, n))
        set_(self, "destinations", _points("destinations", self.destinations))
        set_(self, "robot_visible", bool(self.robot_visible))
        tol = float(self.goal_tolerance)
        if not (np.isfinite(tol) and tol > 0):
            raise InvalidArgument(f"goal_tolerance must be > 0, got {self.goal_tolerance!r}")
        set_(self, "goal_tolerance", tol)
        validate(self)
        if self.destination_policy == "random" and len(self.destinations) < 2:
            raise InvalidArgument(
                "the 'random' destination policy needs at least 2 destinations, "
                f"got {len(self.destinations)}"
            )
        if self.grid is not None and not isinstance(self.grid, OccupancyGrid):
            raise InvalidArgument(f"grid must be an OccupancyGrid or None, got {type(self.grid)}")
        self._check_free()

    def _check_free(self) -> None:
        if self.grid is None:
            return
        for what in ("positions", "goals", "destinations"):
            pts = getattr(self, what)
            if len(pts) == 0:
                continue
            bad = np.flatnonzero(~self.grid.is_free(pts))
            if bad.size:
                raise InvalidArgument(
                    f"scenario {self.name!r}: {what} {bad[:10].tolist()} lie in an obstacle, "
                    f"an unknown cell or outside map {self.grid.name!r}"
                )

    @property
    def n(self) -> int:
        """Number of people."""
        return int(self.positions.shape[0])

    def with_robot_visible(self, visible: bool = True) -> Scenario:
        """A copy in which people do (or do not) see the robot."""
        return replace(self, robot_visible=visible)


# ----------------------------------------------------------------- placing
def _check_count(n: int) -> int:
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 0:
        raise InvalidArgument(f"number of people must be an integer >= 0, got {n!r}")
    return int(n)


def _check_length(name: str, value: float) -> float:
    value = float(value)
    if not (np.isfinite(value) and value > 0):
        raise InvalidArgument(f"{name} must be a finite number > 0, got {value!r}")
    return value


def _check_margin(margin: float) -> float:
    margin = float(margin)
    if not (np.isfinite(margin) and margin >= 0):
        raise InvalidArgument(f"margin must be a finite number >= 0, got {margin!r}")
    return margin


def _fits(p: NDArray, placed: NDArray, radii: NDArray, r: float, margin: float) -> bool:
    if len(placed) == 0:
        return True
    gaps = np.hypot(*(placed - p).T) - radii - r
    return bool(gaps.min() >= margin)


def _place(
    sample: Callable[[int], tuple[NDArray, NDArray]],
    n: int,
    radius: float,
    margin: float,
    what: str,
    separate_goals: bool = True,
) -> tuple[NDArray, NDArray]:
    """Rejection-sample ``n`` (start, goal) pairs whose discs keep ``margin`` apart.

    Goals are kept apart too unless ``separate_goals`` is false (shared destinations).
    """
    starts, goals = np.zeros((n, 2)), np.zeros((n, 2))
    radii = np.full(n, radius)
    tries = 0
    for i in range(n):
        while True:
            tries += 1
            if tries > _TRIES_PER_PERSON * n:
                raise InvalidArgument(
                    f"cannot place {n} people of radius {radius} m {margin} m apart in {what}; "
                    f"placed {i}: use fewer people, a larger area or a smaller margin"
                )
            s, g = sample(i)
            if _fits(s, starts[:i], radii[:i], radius, margin) and (
                not separate_goals or _fits(g, goals[:i], radii[:i], radius, margin)
            ):
                starts[i], goals[i] = s, g
                break
    return starts, goals


# -------------------------------------------------------------- generators
def circle_crossing(
    n: int,
    radius: float = 4.0,
    seed: int = 0,
    *,
    noise: float = 0.5,
    speed: float = DEFAULT_SPEED,
    person_radius: float = _PERSON_RADIUS,
    margin: float = DEFAULT_MARGIN,
    robot_visible: bool = False,
) -> Scenario:
    """People start near a circle and walk to the diametrically opposite point.

    CrowdNav's ``circle_crossing``: a start at a uniform angle on the circle of
    ``radius`` (centred at the origin) plus uniform noise in ``[-noise/2, noise/2]``
    on each axis; the goal is the start mirrored through the centre. Starts
    (and goals) keep ``margin`` between discs. Policy ``"stop"``.

    Examples
    --------
    >>> sc = circle_crossing(4, radius=3.0, seed=7)
    >>> bool(np.all(np.abs(np.hypot(*sc.positions.T) - 3.0) <= 0.5 * np.sqrt(0.5)))
    True
    """
    n = _check_count(n)
    radius = _check_length("circle radius", radius)
    noise, margin = _check_margin(noise), _check_margin(margin)
    rng = np.random.default_rng(seed)

    def sample(_i: int) -> tuple[NDArray, NDArray]:
        angle = rng.uniform(0.0, 2.0 * np.pi)
        p = radius * np.array([np.cos(angle), np.sin(angle)]) + rng.uniform(-0.5, 0.5, 2) * noise
        return p, -p

    starts, goals = _place(sample, n, person_radius, margin, f"a circle of radius {radius} m")
    return Scenario(
        "circle_crossing", starts, goals, speed, person_radius, robot_visible=robot_visible
    )


def square_crossing(
    n: int,
    side: float = 10.0,
    seed: int = 0,
    *,
    speed: float = DEFAULT_SPEED,
    person_radius: float = _PERSON_RADIUS,
    margin: float = DEFAULT_MARGIN,
    robot_visible: bool = False,
) -> Scenario:
    """People start in one half of a square and walk to a random point in the other half.

    CrowdNav's ``square_crossing``: a side ``s = +-1`` at random, the start
    uniform in ``x in s * [0, side/2]``, ``y in [-side/2, side/2]``, the goal
    uniform in the mirrored half ``x in -s * [0, side/2]``. The square is centred
    at the origin. Policy ``"stop"``.

    Examples
    --------
    >>> sc = square_crossing(5, side=8.0, seed=3)
    >>> bool(np.all(np.sign(sc.positions[:, 0]) == -np.sign(sc.goals[:, 0])))
    True
    """
    n = _check_count(n)
    side = _check_length("square side", side)
    margin = _check_margin(margin)
    rng = np.random.default_rng(seed)
    half = side / 2

    def sample(_i: int) -> tuple[NDArray, NDArray]:
        sign = 1.0 if rng.random() < 0.5 else -1.0
        start = np.array([sign * rng.uniform(0, half), rng.uniform(-half, half)])
        goal = np.array([-sign * rng.uniform(0, half), rng.uniform(-half, half)])
        return start, goal

    starts, goals = _place(sample, n, person_radius, margin, f"a square of side {side} m")
    return Scenario(
        "square_crossing", starts, goals, speed, person_radius, robot_visible=robot_visible
    )


def corridor_grid(
    length: float, width: float, resolution: float = _CORRIDOR_RESOLUTION
) -> OccupancyGrid:
    """A closed corridor: free ``length x width`` m centred at the origin, 0.2 m walls.

    Examples
    --------
    >>> g = corridor_grid(10.0, 3.0)
    >>> [round(float(v), 6) for v in g.bounds()]
    [-5.2, -1.7, 5.2, 1.7]
    >>> bool(g.is_free([0.0, 1.45])[0]), bool(g.is_free([0.0, 1.55])[0])
    (True, False)
    """
    length = _check_length("corridor length", length)
    width = _check_length("corridor width", width)
    nx = round((length + 2 * _WALL) / resolution)
    ny = round((width + 2 * _WALL) / resolution)
    wall = round(_WALL / resolution)
    data = np.full((ny, nx), OCCUPIED, np.int8)
    data[wall : ny - wall, wall : nx - wall] = 0
    origin = (-(length / 2 + _WALL), -(width / 2 + _WALL), 0.0)
    return OccupancyGrid(data, resolution, origin, name=f"corridor {length:g} x {width:g} m")


@dataclass(frozen=True)
class _Corridor:
    """Where people may start and head for in a :func:`corridor_grid` corridor.

    ``y_max`` and ``x_max`` bound starts and goals (``radius + margin`` from the
    walls), ``x_min`` is the west edge of the starts (``clear_west`` from the west
    end, or the whole corridor), ``x_goal`` the outer edge of the goal strip
    (``0.5 m + radius`` before an end wall).
    """

    grid: OccupancyGrid
    y_max: float
    x_max: float
    x_min: float
    x_goal: float


def _corridor(
    length: float, width: float, person_radius: float, margin: float, clear_west: float | None
) -> _Corridor:
    """The corridor's map and sampling bounds; a clear error if people do not fit."""
    grid = corridor_grid(length, width)
    y_max = width / 2 - person_radius - margin
    x_max = length / 2 - person_radius - margin
    x_min = -x_max if clear_west is None else -length / 2 + clear_west
    x_goal = length / 2 - person_radius - 0.5
    if y_max < 0 or x_goal - _GOAL_DEPTH <= 0 or x_min >= x_max:
        west = "" if clear_west is None else f" (west {clear_west} m clear)"
        raise InvalidArgument(
            f"a {length} x {width} m corridor{west} is too small "
            f"for people of radius {person_radius} m"
        )
    return _Corridor(grid, y_max, x_max, x_min, x_goal)


def _streams(
    name: str,
    sample: Callable[[int], tuple[NDArray, NDArray]],
    n: int,
    where: str,
    *,
    speed: float,
    person_radius: float,
    margin: float,
    robot_visible: bool,
    policy: DestinationPolicy,
    grid: OccupancyGrid | None = None,
) -> Scenario:
    """Place people walking in streams (starts kept apart, goals may overlap) as a scenario.

    Goals are not kept apart: people of a stream share its end, and nobody waits
    at a goal ("swap" turns back; "stop" ends at one head-on pass).
    """
    starts, goals = _place(sample, n, person_radius, margin, where, separate_goals=False)
    return Scenario(
        name,
        starts,
        goals,
        speed,
        person_radius,
        grid=grid,
        robot_visible=robot_visible,
        destination_policy=policy,
    )


def corridor_flow(
    n: int,
    length: float = 20.0,
    width: float = 4.0,
    seed: int = 0,
    *,
    speed: float = DEFAULT_SPEED,
    person_radius: float = _PERSON_RADIUS,
    margin: float = DEFAULT_MARGIN,
    robot_visible: bool = False,
) -> Scenario:
    """Bidirectional flow in a walled corridor along x, centred at the origin.

    Even-numbered people start in the west half and head for the east end,
    odd-numbered ones the other way. Goals lie in the last 2 m before a point
    ``0.5 m + radius`` from the end wall, at a random height. Starts keep
    ``margin`` between discs (goals may overlap: nobody waits at one), and
    starts and goals keep ``radius + margin`` from the side walls. Policy
    ``"swap"``: on arrival a person walks back, so the two streams keep meeting.
    The map is :func:`corridor_grid`.

    Examples
    --------
    >>> sc = corridor_flow(6, length=12.0, width=3.0, seed=0)
    >>> sc.destination_policy, sc.grid.name
    ('swap', 'corridor 12 x 3 m')
    >>> bool(np.all((sc.positions[::2, 0] < 0) & (sc.goals[::2, 0] > 3)))
    True
    """
    n = _check_count(n)
    margin = _check_margin(margin)
    c = _corridor(length, width, person_radius, margin, clear_west=None)
    rng = np.random.default_rng(seed)

    def sample(i: int) -> tuple[NDArray, NDArray]:
        sign = 1.0 if i % 2 == 0 else -1.0  # direction of travel along x
        start = np.array([-sign * rng.uniform(0.0, c.x_max), rng.uniform(-c.y_max, c.y_max)])
        x = sign * rng.uniform(c.x_goal - _GOAL_DEPTH, c.x_goal)
        return start, np.array([x, rng.uniform(-c.y_max, c.y_max)])

    return _streams(
        "corridor_flow",
        sample,
        n,
        f"a {length} x {width} m corridor",
        speed=speed,
        person_radius=person_radius,
        margin=margin,
        robot_visible=robot_visible,
        policy="swap",
        grid=c.grid,
    )


def corridor_head_on(
    n: int,
    length: float = 14.0,
    width: float = 4.0,
    seed: int = 0,
    *,
    clear_west: float = 3.0,
    speed: float = DEFAULT_SPEED,
    person_radius: float = _PERSON_RADIUS,
    margin: float = DEFAULT_MARGIN,
    robot_visible: bool = False,
) -> Scenario:
    """Everybody walks west in a walled corridor along x: head-on against a robot heading east.

    Starts are uniform over the corridor except its west ``clear_west`` metres
    (where a robot starting at the west end stands), at a random height; goals
    lie in the last 2 m before a point ``0.5 m + radius`` from the west wall.
    Starts keep ``margin`` between discs (goals may overlap), and starts and
    goals keep ``radius + margin`` from the side walls. Policy ``"stop"``: one
    head-on pass each. The map is :func:`corridor_grid`; the simulator's default
    robot start and goal are 1.5 m from the west and east ends.

    Examples
    --------
    >>> sc = corridor_head_on(8, seed=1)
    >>> sc.grid.name, sc.destination_policy
    ('corridor 14 x 4 m', 'stop')
    >>> bool(np.all(sc.goals[:, 0] < sc.positions[:, 0]))  # all walk west
    True
    >>> bool(np.all(sc.positions[:, 0] >= -7.0 + 3.0))  # the west end is left clear
    True
    """
    n = _check_count(n)
    margin, clear_west = _check_margin(margin), _check_margin(clear_west)
    c = _corridor(length, width, person_radius, margin, clear_west)
    rng = np.random.default_rng(seed)

    def sample(_i: int) -> tuple[NDArray, NDArray]:
        start = np.array([rng.uniform(c.x_min, c.x_max), rng.uniform(-c.y_max, c.y_max)])
        x = -rng.uniform(c.x_goal - _GOAL_DEPTH, c.x_goal)
        return start, np.array([x, rng.uniform(-c.y_max, c.y_max)])

    return _streams(
        "corridor_head_on",
        sample,
        n,
        f"a {length} x {width} m corridor",
        speed=speed,
        person_radius=person_radius,
        margin=margin,
        robot_visible=robot_visible,
        policy="stop",
        grid=c.grid,
    )


def perpendicular_crossing(
    n: int,
    length: float = 8.0,
    width: float = 8.0,
    seed: int = 0,
    *,
    speed: float = DEFAULT_SPEED,
    person_radius: float = _PERSON_RADIUS,
    margin: float = DEFAULT_MARGIN,
    robot_visible: bool = False,
) -> Scenario:
    """People cross the x axis at right angles, back and forth (open space, centred at 0).

    Each person picks a side ``s = +-1`` at random, starts at a uniform
    ``x in [-length/2, length/2]`` and ``y in -s [0, width/2]`` (its own half)
    and walks to the far edge ``y = s width/2`` at about the same ``x``
    (``+-0.5`` m). Policy ``"swap"``: it walks back to its start and crosses
    again, so a robot travelling along the x axis meets people crossing its path
    perpendicularly for the whole run. Starts keep ``margin`` between discs;
    goals may overlap (they lie on two lines, which hold only about
    ``2 length / (2 radius + margin)`` separate discs, and nobody waits at one).

    Examples
    --------
    >>> sc = perpendicular_crossing(6, seed=2)
    >>> sc.destination_policy
    'swap'
    >>> bool(np.all(np.sign(sc.goals[:, 1]) != np.sign(sc.positions[:, 1])))
    True
    >>> bool(np.all(np.abs(sc.goals[:, 1]) == 4.0))
    True
    """
    n = _check_count(n)
    length = _check_length("crossing length", length)
    width = _check_length("crossing width", width)
    margin = _check_margin(margin)
    rng = np.random.default_rng(seed)
    half_x, half_y = length / 2, width / 2

    def sample(_i: int) -> tuple[NDArray, NDArray]:
        sign = 1.0 if rng.random() < 0.5 else -1.0
        x = rng.uniform(-half_x, half_x)
        start = np.array([x, -sign * rng.uniform(0.1, half_y)])
        goal = np.array([np.clip(x + rng.uniform(-0.5, 0.5), -half_x, half_x), sign * half_y])
        return start, goal

    return _streams(
        "perpendicular_crossing",
        sample,
        n,
        f"a {length} x {width} m crossing area",
        speed=speed,
        person_radius=person_radius,
        margin=margin,
        robot_visible=robot_visible,
        policy="swap",
    )


def _poi_array(points: Any) -> NDArray[np.float64]:
    """Points of interest as (K, 2): a mapping or sequence of ``.xy`` objects or pairs."""
    values = list(points.values()) if isinstance(points, Mapping) else points
    if isinstance(values, np.ndarray):
        return _points("points_of_interest", values)
    return _points("points_of_interest", [getattr(v, "xy", v) for v in values])


def _component_of(labels: NDArray, grid: OccupancyGrid, pts: NDArray) -> NDArray[np.int64]:
    """Walkable-component label of each point (0 where not walkable or outside)."""
    cells = grid.world_to_cell(pts)
    inside = grid.cells_in_bounds(cells)
    out = np.zeros(len(pts), np.int64)
    out[inside] = labels[cells[inside, 1], cells[inside, 0]]
    return out


def random_destinations(
    grid: OccupancyGrid,
    n: int,
    seed: int = 0,
    points_of_interest: Any = None,
    *,
    n_destinations: int = 8,
    speed: float = DEFAULT_SPEED,
    person_radius: float = _PERSON_RADIUS,
    margin: float = DEFAULT_MARGIN,
    goal_tolerance: float = 1.0,
    robot_visible: bool = False,
) -> Scenario:
    """People walk between random destinations on a map.

    Destinations are the ``points_of_interest`` (a mapping or sequence of
    points, or of objects with an ``.xy`` such as
    :data:`crowdplan.maps.station.STATION_POIS`), or else ``n_destinations``
    points drawn from the free space at least ``4 * goal_tolerance`` apart.
    Starts are uniform over the cells whose centre keeps ``person_radius +
    margin`` from every obstacle cell centre, jittered within the cell, in the
    same connected walkable region as the destinations (walkable: clearance
    ``> person_radius``), keeping ``margin`` between discs. Each person's first
    goal is a destination farther than ``goal_tolerance``; on arrival the
    simulator draws another (policy ``"random"``). The default tolerance,
    1 m, lets several people share a destination.

    Raises
    ------
    InvalidArgument
        A point of interest is not walkable for a person's disc, or points of
        interest lie in regions that are not connected; or the map has no room.

    Examples
    --------
    >>> from crowdplan.maps.station import station_grid, STATION_POIS
    >>> sc = random_destinations(station_grid(), 10, seed=0, points_of_interest=STATION_POIS)
    >>> sc.n, sc.destinations.shape, sc.destination_policy
    (10, (16, 2), 'random')
    """
    n, margin = _check_count(n), _check_margin(margin)
    rng = np.random.default_rng(seed)
    walkable = ~grid.inflated_mask(person_radius)
    count, labels = cv2.connectedComponents(walkable.astype(np.uint8), connectivity=8)
    if count < 2:
        raise InvalidArgument(f"map {grid.name!r} has no room for a person of r={person_radius} m")
    if points_of_interest is not None:
        destinations = _poi_array(points_of_interest)
        region = _poi_region(grid, labels, destinations)
    else:
        sizes = np.bincount(labels.ravel())
        region = int(np.argmax(sizes[1:]) + 1)
    spawn = (~grid.inflated_mask(person_radius + margin)) & (labels == region)
    iy, ix = np.nonzero(spawn)
    if ix.size == 0:
        raise InvalidArgument(f"map {grid.name!r} has no free cell with {person_radius + margin} m")
    cells = np.column_stack([ix, iy])

    def draw_free() -> NDArray:
        k = rng.integers(len(cells))
        jitter = rng.uniform(-0.5, 0.5, 2)
        return grid.grid_to_world(cells[k] + 0.5 + jitter)[0]

    if points_of_interest is None:
        destinations = _spread(draw_free, n_destinations, 4 * goal_tolerance, grid.name)

    def sample(_i: int) -> tuple[NDArray, NDArray]:
        start = draw_free()
        far = np.flatnonzero(np.hypot(*(destinations - start).T) > goal_tolerance)
        return start, destinations[rng.choice(far)] if far.size else destinations[0]

    starts, goals = _place(
        sample, n, person_radius, margin, f"map {grid.name!r}", separate_goals=False
    )
    return Scenario(
        "random_destinations",
        starts,
        goals,
        speed,
        person_radius,
        grid=grid,
        robot_visible=robot_visible,
        destination_policy="random",
        destinations=destinations,
        goal_tolerance=goal_tolerance,
    )


def _poi_region(grid: OccupancyGrid, labels: NDArray, destinations: NDArray) -> int:
    """The one walkable region every point of interest lies in, or an error naming the rest."""
    if len(destinations) < 2:
        raise InvalidArgument(f"need at least 2 points of interest, got {len(destinations)}")
    comp = _component_of(labels, grid, destinations)
    bad = np.flatnonzero(comp == 0)
    if bad.size:
        raise InvalidArgument(
            f"points of interest {bad.tolist()} ({destinations[bad].tolist()}) are not "
            f"walkable for a person's disc on map {grid.name!r}"
        )
    if np.unique(comp).size > 1:
        raise InvalidArgument(
            f"points of interest lie in {np.unique(comp).size} unconnected regions of "
            f"map {grid.name!r}: labels {comp.tolist()}"
        )
    return int(comp[0])


def _spread(draw: Callable[[], NDArray], k: int, gap: float, where: str) -> NDArray:
    if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 2:
        raise InvalidArgument(f"n_destinations must be an integer >= 2, got {k!r}")
    out: list[NDArray] = []
    for _ in range(_TRIES_PER_PERSON * k):
        p = draw()
        if all(np.hypot(*(p - q)) >= gap for q in out):
            out.append(p)
            if len(out) == k:
                return np.array(out)
    raise InvalidArgument(f"cannot spread {k} destinations {gap} m apart on map {where!r}")


# ---------------------------------------------------------------- registry
def _station_destinations(
    n: int, seed: int = 0, grid: OccupancyGrid | None = None, points_of_interest: Any = None, **kw
) -> Scenario:
    """:func:`random_destinations`, on the bundled station and its points by default."""
    if grid is None:
        from crowdplan.maps.bundled import load_map
        from crowdplan.maps.station import STATION_POIS

        grid = load_map("station")
        points_of_interest = STATION_POIS if points_of_interest is None else points_of_interest
    return random_destinations(grid, n, seed, points_of_interest, **kw)


for _name, _generator_fn in (
    ("circle_crossing", circle_crossing),
    ("square_crossing", square_crossing),
    ("corridor_flow", corridor_flow),
    ("corridor_head_on", corridor_head_on),
    ("perpendicular_crossing", perpendicular_crossing),
    ("random_destinations", _station_destinations),
):
    SCENARIOS.register(_name, _generator_fn)
del _name, _generator_fn


def scenario_names() -> list[str]:
    """Names :func:`make_scenario` accepts."""
    return SCENARIOS.names()


def scenario_takes_map(name: str) -> bool:
    """Whether the scenario is generated on a caller's map (its generator takes ``grid``).

    Raises
    ------
    InvalidArgument
        Unknown name (the message lists the names).

    Examples
    --------
    >>> scenario_takes_map("random_destinations"), scenario_takes_map("corridor_flow")
    (True, False)
    """
    return "grid" in inspect.signature(_generator(name)).parameters


def scenario_brings_map(name: str) -> bool:
    """Whether the scenario plays on a map of its own: it takes none and carries a ``grid``.

    Decided from the scenario itself (an empty crowd of it), not from a list of names.

    Examples
    --------
    >>> [n for n in scenario_names() if scenario_brings_map(n)]
    ['corridor_flow', 'corridor_head_on']
    """
    return not scenario_takes_map(name) and make_scenario(name, 0).grid is not None


def _generator(name: str) -> Callable[..., Scenario]:
    return SCENARIOS.get(name).obj


def make_scenario(name: str, n: int, seed: int = 0, **kwargs: Any) -> Scenario:
    """Generate a registered scenario by name (for the CLI and benchmarks).

    ``random_destinations`` without a ``grid`` plays on the bundled station
    map (``load_map("station")``) between its points of interest.

    Raises
    ------
    InvalidArgument
        Unknown name (the message lists the names) or an argument the generator
        does not take.

    Examples
    --------
    >>> make_scenario("corridor_flow", 4, seed=2, width=3.0).grid.name
    'corridor 20 x 3 m'
    >>> make_scenario("spiral", 4)
    Traceback (most recent call last):
    ...
    crowdplan.core.InvalidArgument: no scenario named 'spiral'; scenarios: circle_crossing, \
square_crossing, corridor_flow, corridor_head_on, perpendicular_crossing, random_destinations
    """
    generator = _generator(name)
    try:
        return generator(n=n, seed=seed, **kwargs)
    except TypeError as exc:
        raise InvalidArgument(f"scenario {name!r}: {exc}") from exc
