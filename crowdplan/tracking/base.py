"""The tracker interface shared by every path follower, input validation, parameter bases.

A tracker turns a path (numpy arrays, as every planner returns it) into one
velocity command per control cycle.  Every tracker in :mod:`crowdplan.tracking`
implements the :class:`Tracker` protocol, so navigation code and the simulator
can swap an MPC for a baseline without changing a line.  The trackers'
parameter classes share their common fields (limits, tolerances, horizon,
references, radii), each declared once with its rule and meaning, through
:class:`TrackerParams`, :class:`MPCParams` and :class:`PointPParams`.

Conventions
-----------
* Frames and units follow REP-103: world frame, metres, radians, yaw
  counter-clockwise.  ``state`` is ``(x, y, theta)`` of the robot's reference
  point (the wheel-axle centre of the wheelchair), optionally followed by the
  measured forward speed ``v`` and yaw rate ``w``: ``(x, y, theta, v, w)``.
* ``obstacles`` are convex polygons in the world frame, each a ``(K, 2)``
  array of vertices (``K >= 1``; one vertex is a point obstacle, two a segment).
  :func:`crowdplan.tracking.obstacles.extract_obstacles` produces them from
  laser scans.
* Caller mistakes (an empty path, a NaN in the state, a waypoint outside the
  given bounds) raise :class:`crowdplan.core.InvalidArgument` at once.  Trouble
  inside the controller (an infeasible QP, a solver failure) never raises: the
  tracker brakes and says so in :attr:`Command.status`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crowdplan.core import InvalidArgument
from crowdplan.core.fields import integer, nonnegative, one_of, positive, validate
from crowdplan.robots.geometry import RobotGeometry

__all__ = [
    "STATUSES",
    "Command",
    "MPCParams",
    "PathArrays",
    "PointPParams",
    "Tracker",
    "TrackerParams",
    "as_obstacles",
    "as_path",
    "as_state",
    "as_time",
    "params_with_geometry",
]

#: The wheelchair's geometry, whose radii are the trackers' defaults.
_WHEELCHAIR = RobotGeometry()

#: Every value :attr:`Command.status` can take.
#:
#: ``"tracking"``
#:     following the path (MPC solved, or the baseline's pursuit law).
#: ``"tracking_relaxed"``
#:     following the path on the wheelchair MPC's fallback QP: P was inside its
#:     obstacle margin, the QP had no solution, the one with P's smaller
#:     fallback margin had (``WheelchairParams.fallback_robot_radius``; the
#:     body's planes unchanged).
#: ``"aligning"``
#:     at the start of a path, turning in place towards it (the initial
#:     heading was far off; see :class:`crowdplan.tracking.WheelchairParams`).
#: ``"recovering"``
#:     stalled short of the goal (at rest for ``stall_steps``); turning in place
#:     towards the nearest direction the body may drive (the footprint is a disc
#:     about the axle, so the turn moves no part of it closer to anything).
#: ``"final_heading"``
#:     the final position is reached; turning in place to the final yaw.
#: ``"done"``
#:     position and heading reached; the command is zero from now on.
#: ``"braking_infeasible"``
#:     the MPC problem had no solution (e.g. an obstacle appeared inside the
#:     stopping distance); the tracker brakes within the comfort limit.
#: ``"braking_solver_failed"``
#:     the solver stopped without a solution accurate enough to trust (iteration
#:     limit, or the optional wall-clock limit on a real robot; numerical trouble);
#:     the tracker brakes the same way.
#: ``"emergency"``
#:     a tracked person closes in so that the people's hard planes
#:     (``WheelchairParams.people_planes``) have no solution: the QP with them
#:     soft, the emergency deceleration and reversing allowed, had one.
#: ``"braking_emergency"``
#:     that QP too had none: the tracker brakes at the emergency deceleration.
#: ``"idle"``
#:     no path has been set; the command is zero.
STATUSES: tuple[str, ...] = (
    "tracking",
    "tracking_relaxed",
    "aligning",
    "recovering",
    "final_heading",
    "done",
    "braking_infeasible",
    "braking_solver_failed",
    "emergency",
    "braking_emergency",
    "idle",
)


@dataclass(frozen=True)
class Command:
    """One velocity command, with what the tracker knows about it.

    Parameters
    ----------
    v : float
        Forward speed in m/s (body x axis).
    w : float
        Yaw rate in rad/s, counter-clockwise positive.
    joystick : tuple of float or None
        ``(x_J, y_J)`` joystick deflection for the wheelchair (see
        :func:`crowdplan.tracking.wheelchair.velocity_to_joystick`); ``None`` for
        bases that take velocities.
    status : str
        One of :data:`STATUSES`.
    solve_time_s : float
        Wall time spent in the optimiser for this command (0 for trackers
        without one).
    info : dict
        Diagnostics.  MPC trackers put the predicted trajectory of the
        controlled point under ``"prediction"`` (``(N + 1, 2)``) and the active
        obstacle half-planes under ``"half_planes"`` as ``(normals (M, 2),
        offsets (M,))``.  Not part of equality or hashing.
    vx, vy : float
        Body-frame velocity for an omnidirectional base (``vx`` equals ``v``
        there); 0 for a differential drive.

    Examples
    --------
    >>> cmd = Command(v=0.3, w=-0.1, joystick=None, status="tracking")
    >>> cmd.is_braking
    False
    """

    v: float
    w: float
    joystick: tuple[float, float] | None = None
    status: str = one_of(*STATUSES, default="tracking")
    solve_time_s: float = 0.0
    info: dict[str, Any] = field(default_factory=dict, compare=False, hash=False)
    vx: float = 0.0
    vy: float = 0.0

    def __post_init__(self) -> None:
        validate(self)

    @property
    def is_braking(self) -> bool:
        """Whether this is the safe fallback (infeasible QP or failed solver)."""
        return self.status.startswith("braking")

    @classmethod
    def zero(cls, status: str, *, joystick: bool = False, **info: Any) -> Command:
        """A standstill command with the given status.

        Examples
        --------
        >>> Command.zero("idle").v
        0.0
        """
        return cls(0.0, 0.0, (0.0, 0.0) if joystick else None, status, 0.0, dict(info))


@runtime_checkable
class Tracker(Protocol):
    """What navigation code needs from a path follower.

    A tracker is stateful: :meth:`set_path` gives it a path, then
    :meth:`step` is called once per control cycle until :attr:`done`.

    A tracker may also have ``prepare()``, not part of the protocol: the
    one-off work its first steps would do (solver set-ups, compiled code),
    done before the control loop.  :class:`crowdplan.navigation.Navigator`
    calls it when present; ``set_geometry(geometry)``, the robot's radii
    (:class:`crowdplan.robots.RobotGeometry`), which the navigator calls once so
    the tracker keeps off obstacles the body the planner planned for; and
    ``set_people(discs, speeds=...)``, the tracked people's discs and speeds for
    the next steps (the wheelchair MPC's fallback QP), which the navigator calls
    before every step.
    """

    def set_path(
        self,
        positions: ArrayLike,
        yaw: ArrayLike | None = None,
        times: ArrayLike | None = None,
    ) -> None:
        """Replace the path: positions ``(N, 2)``, optional yaw and times ``(N,)``."""
        ...

    def step(self, state: ArrayLike, t: float, obstacles: Sequence[ArrayLike] = ()) -> Command:
        """Return the command for ``state`` at time ``t`` given convex obstacles."""
        ...

    @property
    def done(self) -> bool:
        """Whether the final position and heading have been reached."""
        ...

    def reset(self) -> None:
        """Forget the path and all internal state (warm starts, progress)."""
        ...


@dataclass(frozen=True, eq=False)
class PathArrays:
    """A validated path: read-only float arrays.

    Attributes
    ----------
    positions : ndarray, shape (N, 2)
    yaw : ndarray, shape (N,), or None
    times : ndarray, shape (N,), strictly increasing, or None
    """

    positions: NDArray[np.float64]
    yaw: NDArray[np.float64] | None
    times: NDArray[np.float64] | None

    def __len__(self) -> int:
        return int(self.positions.shape[0])


def _readonly(a: NDArray[np.float64]) -> NDArray[np.float64]:
    a = np.array(a, dtype=float)  # a copy: never alias the caller's array
    a.setflags(write=False)
    return a


def as_path(
    positions: ArrayLike,
    yaw: ArrayLike | None = None,
    times: ArrayLike | None = None,
    *,
    bounds: tuple[float, float, float, float] | None = None,
) -> PathArrays:
    """Validate a path and return read-only copies of its arrays.

    Parameters
    ----------
    positions : array_like, shape (N, 2)
        Waypoints, ``N >= 1``.  A single waypoint is a go-to-goal task.
    yaw, times : array_like, shape (N,), optional
        Headings (the last one is the final heading) and time stamps
        (strictly increasing).
    bounds : (x_min, y_min, x_max, y_max), optional
        Workspace (e.g. the map's extent).  A tracker has no map, so without
        bounds any finite waypoint is accepted.

    Raises
    ------
    InvalidArgument
        Empty path, wrong shapes, non-finite values, times not increasing, or
        a waypoint outside ``bounds`` (the message names its index).

    Examples
    --------
    >>> as_path([[0, 0], [1, 0]]).positions.shape
    (2, 2)
    >>> as_path([[0, 0], [5, 0]], bounds=(0, 0, 4, 4))
    Traceback (most recent call last):
    ...
    crowdplan.core.InvalidArgument: waypoint 1 at (5, 0) is outside the bounds (0, 0, 4, 4)
    """
    pos = np.asarray(positions, dtype=float)
    if pos.ndim != 2 or pos.shape[1] != 2:
        raise InvalidArgument(f"path positions must have shape (N, 2), got {pos.shape}")
    if pos.shape[0] == 0:
        raise InvalidArgument("path is empty: at least one waypoint is needed")
    if not np.all(np.isfinite(pos)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(pos), axis=1))[0])
        raise InvalidArgument(f"waypoint {bad} is not finite: {pos[bad].tolist()}")
    yaw_a = _optional_column(yaw, "yaw", len(pos))
    times_a = _optional_column(times, "times", len(pos))
    if times_a is not None and np.any(np.diff(times_a) <= 0):
        raise InvalidArgument("path times must be strictly increasing")
    if bounds is not None:
        _check_bounds(pos, bounds)
    return PathArrays(
        _readonly(pos),
        None if yaw_a is None else _readonly(yaw_a),
        None if times_a is None else _readonly(times_a),
    )


def _optional_column(a: ArrayLike | None, name: str, n: int) -> NDArray[np.float64] | None:
    if a is None:
        return None
    arr = np.asarray(a, dtype=float)
    if arr.shape != (n,):
        raise InvalidArgument(f"path {name} must have shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidArgument(f"path {name} contains non-finite values")
    return arr


def _check_bounds(pos: NDArray[np.float64], bounds: tuple[float, float, float, float]) -> None:
    x0, y0, x1, y1 = (float(b) for b in bounds)
    if not (x0 < x1 and y0 < y1):
        raise InvalidArgument(f"bounds {bounds} must be (x_min, y_min, x_max, y_max)")
    outside = (pos[:, 0] < x0) | (pos[:, 0] > x1) | (pos[:, 1] < y0) | (pos[:, 1] > y1)
    if np.any(outside):
        i = int(np.flatnonzero(outside)[0])
        px, py = (f"{c:g}" for c in pos[i])
        b = ", ".join(f"{c:g}" for c in (x0, y0, x1, y1))
        raise InvalidArgument(f"waypoint {i} at ({px}, {py}) is outside the bounds ({b})")


def as_state(state: ArrayLike) -> NDArray[np.float64]:
    """Validate a robot state ``(x, y, theta)`` or ``(x, y, theta, v, w)``.

    Returns a new float array of length 3 or 5.

    Raises
    ------
    InvalidArgument
        Wrong length or a non-finite entry (a NaN pose from localisation must
        not silently become a command).

    Examples
    --------
    >>> as_state((1, 2, 0.5)).tolist()
    [1.0, 2.0, 0.5]
    """
    s = np.array(state, dtype=float).reshape(-1)
    if s.shape[0] not in (3, 5):
        raise InvalidArgument(f"state must be (x, y, theta) or (x, y, theta, v, w), got {s.shape}")
    if not np.isfinite(s).all():
        raise InvalidArgument(f"state is not finite: {s.tolist()}")
    return s


def as_time(t: float) -> float:
    """Validate a time stamp (finite seconds).

    Examples
    --------
    >>> as_time(1)
    1.0
    """
    tf = float(t)
    if not math.isfinite(tf):
        raise InvalidArgument(f"time must be finite, got {t!r}")
    return tf


def as_obstacles(obstacles: Sequence[ArrayLike]) -> list[NDArray[np.float64]]:
    """Validate obstacle polygons: each ``(K, 2)`` with ``K >= 1``, finite.

    A bare ``(2,)`` point is accepted as a one-vertex polygon.

    Examples
    --------
    >>> [o.shape for o in as_obstacles([[[1, 1], [2, 1], [2, 2]], [3, 3]])]
    [(3, 2), (1, 2)]
    """
    out = []
    for i, ob in enumerate(obstacles):
        a = np.asarray(ob, dtype=float)
        if a.shape == (2,):
            a = a.reshape(1, 2)
        if a.ndim != 2 or a.shape[1] != 2 or a.shape[0] == 0:
            raise InvalidArgument(f"obstacle {i} must have shape (K, 2) with K >= 1, got {a.shape}")
        out.append(a)
    if out and not np.isfinite(np.concatenate(out)).all():  # one check for all: a hot path
        bad = next(i for i, a in enumerate(out) if not np.isfinite(a).all())
        raise InvalidArgument(f"obstacle {bad} has non-finite vertices")
    return out


def params_with_geometry(params: Any, geometry: Any, fields: dict[str, str]) -> Any:
    """``params`` with the radii that ``geometry`` gives.

    ``fields`` maps each radius field of the parameter class to the geometry
    attribute it takes (e.g. ``{"robot_radius": "p_margin"}``). A field left at
    its class default takes the geometry's value; a field set to ``None``
    (a feature turned off, such as the wheelchair MPC's body planes) stays
    ``None``; a field set to another value contradicts the geometry and is an
    error, never silently replaced.

    Raises
    ------
    InvalidArgument
        Naming the field, its value and the geometry's.

    Examples
    --------
    >>> from dataclasses import dataclass
    >>> from types import SimpleNamespace
    >>> @dataclass(frozen=True)
    ... class P:
    ...     robot_radius: float = 0.4
    >>> params_with_geometry(P(), SimpleNamespace(p_margin=0.3), {"robot_radius": "p_margin"})
    P(robot_radius=0.3)
    >>> params_with_geometry(P(0.2), SimpleNamespace(p_margin=0.3), {"robot_radius": "p_margin"})
    Traceback (most recent call last):
    ...
    crowdplan.core.InvalidArgument: P.robot_radius is 0.2 but the robot's geometry gives \
p_margin 0.3: set the radius through the geometry
    """
    defaults = {f.name: f.default for f in dataclasses.fields(params)}
    changes = {}
    for name, attr in fields.items():
        value, wanted = getattr(params, name), getattr(geometry, attr)
        if value is None or value == wanted:
            continue
        if value != defaults[name]:
            raise InvalidArgument(
                f"{type(params).__name__}.{name} is {value!r} but the robot's geometry gives "
                f"{attr} {wanted!r}: set the radius through the geometry"
            )
        changes[name] = wanted
    return dataclasses.replace(params, **changes) if changes else params


# ------------------------------------------------------------- parameters
@dataclass(frozen=True)
class TrackerParams:
    """What every tracker's parameters hold: its limits and its arrival tolerances.

    Each field is declared (rule and default) once here; a tracker whose default
    differs re-declares the field with its own default and keeps the rule. A
    subclass's ``__post_init__`` calls this one's first, then checks the rules
    that tie its fields together.

    Attributes
    ----------
    v_max : float
        Speed limit, m/s (of P for the wheelchair's point-P trackers).
    a_max : float
        Per-axis acceleration limit, m/s^2 (``a_max tau`` per step for the MPCs).
    goal_tolerance : float
        Distance to the final reference that counts as arrived, m.
    yaw_tolerance : float
        Final heading tolerance, rad.

    Examples
    --------
    >>> from crowdplan.tracking import OmniParams, PurePursuitParams
    >>> PurePursuitParams().v_max, OmniParams().v_max  # this default; the omni base's own
    (0.55, 0.5)
    >>> OmniParams(v_max=0.0)  # the rule declared here
    Traceback (most recent call last):
    ...
    crowdplan.core.InvalidArgument: OmniParams.v_max must be > 0, got 0.0
    """

    v_max: float = positive(0.55)
    a_max: float = positive(0.2)
    goal_tolerance: float = positive(0.1)
    yaw_tolerance: float = positive(0.05)

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class MPCParams(TrackerParams):
    """A :class:`TrackerParams` with what the MPC trackers add: the horizon and the references.

    Attributes
    ----------
    tau : float
        Sampling time, s.
    N : int
        Horizon (15 steps = 3 s, longer than stopping from ``v_max``).
    switch_radius : float
        Waypoint switching radius, m (:mod:`crowdplan.tracking.wheelchair`).
    approach_speed : float or None
        Speed of the stage references towards the intermediate goal, m/s;
        ``None`` for a constant reference.
    robot_radius : float
        Obstacle margin around the controlled point, m.
    """

    tau: float = positive(0.2)
    N: int = integer(15, ge=1)
    switch_radius: float = positive(1.2)
    approach_speed: float | None = positive(0.55, none=True)
    robot_radius: float = nonnegative(_WHEELCHAIR.p_margin)


@dataclass(frozen=True)
class PointPParams(MPCParams):
    """A :class:`MPCParams` with what the wheelchair's point-P trackers add: P and the body.

    Attributes
    ----------
    epsilon : float
        Distance of P ahead of the axle, m (0.5: the footboard).
    K_theta : float
        Gain of the final-heading controller, 1/s.
    w_max_heading : float
        Yaw-rate limit of the final-heading phase, rad/s.
    body_radius : float or None
        Radius of the chair's disc footprint about the axle centre, m (the
        ``body_radius`` of the robot's :class:`~crowdplan.robots.RobotGeometry`);
        ``None``: P only.
    body_margin : float
        Extra clearance of the axle beyond ``body_radius``, m.
    """

    epsilon: float = positive(0.5)
    K_theta: float = positive(1.0)
    w_max_heading: float = positive(0.5)
    body_radius: float | None = positive(_WHEELCHAIR.body_radius, none=True)
    body_margin: float = nonnegative(0.05)

    @property
    def du_max(self) -> float:
        """Largest per-axis change of P's velocity in one step, m/s."""
        return self.a_max * self.tau
