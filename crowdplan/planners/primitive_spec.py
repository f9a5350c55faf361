"""What a motion primitive is: the unicycle model, the state lattice, the library's settings.

The pieces :mod:`crowdplan.planners.primitives` computes a library from and
checks it against: :class:`UnicycleModel` (speed, turn-rate and acceleration
limits), :class:`LatticeSpec` (cell size and the 4, 8 or 16 rational-slope
headings), :class:`LibraryConfig` (which targets, the cost weights, the
solver), :func:`integrate_controls` (the exact re-integration every primitive
passes before it is kept), :func:`enumerate_targets` and the eight symmetries
of the square that let one primitive stand for its orbit.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crowdplan.core import InvalidArgument
from crowdplan.core.fields import integer, nonnegative, one_of, positive, real, validate

__all__ = [
    "END_TOLERANCE",
    "LIMIT_TOLERANCE",
    "LatticeSpec",
    "LibraryConfig",
    "LibraryMismatch",
    "UnicycleModel",
    "enumerate_targets",
    "integrate_controls",
]

# Integer direction vectors of the 16 rational-slope headings, counter-clockwise
# from +x; the 8 and 4 heading sets are every second and fourth of them.
_HEADING_VECTORS_16 = (
    (1, 0), (2, 1), (1, 1), (1, 2), (0, 1), (-1, 2), (-1, 1), (-2, 1),
    (-1, 0), (-2, -1), (-1, -1), (-1, -2), (0, -1), (1, -2), (1, -1), (2, -1),
)  # fmt: skip

# Gauss-Legendre nodes and weights on [0, 1] (6 points: exact for degree 11).
_GL_X, _GL_W = np.polynomial.legendre.leggauss(6)
_GL_NODES = 0.5 * (_GL_X + 1.0)
_GL_WEIGHTS = 0.5 * _GL_W

# Accept a solution whose re-integrated end state is this close to the lattice state.
END_TOLERANCE = 1e-6
# Limits must hold on the re-integrated knots up to this round-off.
LIMIT_TOLERANCE = 1e-9
# Relative margin of the OCP's interior state bounds inside the model's limits.
_BOUND_MARGIN = 1e-7
# Centreline pieces shorter than this (metres) are round-off at cell corners.
_SLIVER_M = 1e-9
# Samples per control interval of the polyline used for the cells.
_CELL_SUBSAMPLES = 8

# The 8 symmetries of the square: integer matrices acting on (x, y).
_D4 = tuple(
    np.array(m, dtype=np.int64)
    for m in (
        [[1, 0], [0, 1]], [[0, -1], [1, 0]], [[-1, 0], [0, -1]], [[0, 1], [-1, 0]],
        [[1, 0], [0, -1]], [[0, 1], [1, 0]], [[-1, 0], [0, 1]], [[0, -1], [-1, 0]],
    )
)  # fmt: skip


class LibraryMismatch(InvalidArgument):
    """A primitive library does not fit the map, model or format it is used with."""


# --------------------------------------------------------------------- specs
@dataclass(frozen=True)
class UnicycleModel:
    """Limits and cost weights of the second-order unicycle (see the module docstring).

    Examples
    --------
    >>> UnicycleModel().v_max
    0.55
    """

    v_max: float = positive(0.55)
    v_min: float = real(0.0, le=0.0, note="rest is a state")
    omega_max: float = positive(1.0)
    a_max: float = positive(0.2)
    alpha_max: float = positive(1.0)
    w_a: float = nonnegative(2.5)
    w_alpha: float = nonnegative(0.1)

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class LatticeSpec:
    """The state lattice: position spacing, map resolution, headings and speeds.

    Parameters
    ----------
    spacing : float
        Distance between neighbouring lattice points, metres; an integer
        multiple of ``resolution``.
    resolution : float
        Cell size of the maps the library's cells are made for, metres.
    n_headings : {4, 8, 16}
        Number of (rational-slope) headings.
    speeds : tuple of float
        Speeds of lattice states, m/s; the first is 0 (rest).
    """

    spacing: float = positive(0.3, unit="m")
    resolution: float = positive(0.05, unit="m")
    n_headings: int = one_of(4, 8, 16, default=16)
    speeds: tuple[float, ...] = (0.0, 0.5)

    def __post_init__(self) -> None:
        object.__setattr__(self, "speeds", tuple(float(s) for s in self.speeds))
        validate(self)
        ratio = self.spacing / self.resolution
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
            raise InvalidArgument(
                f"lattice spacing {self.spacing:g} m is not an integer multiple of the map "
                f"resolution {self.resolution:g} m"
            )
        if not self.speeds or self.speeds[0] != 0.0 or any(s <= 0 for s in self.speeds[1:]):
            raise InvalidArgument(f"speeds must start with 0 then be > 0, got {self.speeds}")

    @property
    def cells_per_step(self) -> int:
        """Map cells per lattice step, ``spacing / resolution``."""
        return round(self.spacing / self.resolution)

    @property
    def heading_vectors(self) -> NDArray[np.int64]:
        """Integer direction vectors (n_headings, 2) of the headings."""
        step = 16 // self.n_headings
        return np.array(_HEADING_VECTORS_16[::step], dtype=np.int64)

    @property
    def heading_angles(self) -> NDArray[np.float64]:
        """Heading angles in [-pi, pi), radians."""
        vec = self.heading_vectors
        ang = np.arctan2(vec[:, 1], vec[:, 0]).astype(np.float64)
        return np.where(ang >= np.pi, ang - 2 * np.pi, ang)

    @property
    def n_speeds(self) -> int:
        """Number of lattice speeds."""
        return len(self.speeds)

    @property
    def n_shapes(self) -> int:
        """Number of (heading, speed) pairs."""
        return self.n_headings * self.n_speeds


@dataclass(frozen=True)
class LibraryConfig:
    """Everything that defines a library: model, lattice, neighbourhood and OCP size.

    Parameters
    ----------
    model : UnicycleModel
    lattice : LatticeSpec
    rest_radius : float
        Largest displacement, lattice units, of a rest-to-rest primitive.
    move_radius : float
        Largest displacement, lattice units, of the other primitives.
    max_turn : int
        Largest heading change, in heading steps, of a primitive that moves.
    intervals : int
        Control intervals per primitive.
    max_duration : float
        Upper bound on a primitive's duration, seconds.
    """

    model: UnicycleModel = field(default_factory=UnicycleModel)
    lattice: LatticeSpec = field(default_factory=LatticeSpec)
    rest_radius: float = real(3.0, ge=1.0, finite=False, unit="lattice step")
    move_radius: float = real(4.0, ge=1.0, finite=False, unit="lattice step")
    max_turn: int = integer(2, ge=0)
    intervals: int = integer(20, ge=2, le=200)
    max_duration: float = positive(20.0, finite=False, unit="s")

    def __post_init__(self) -> None:
        validate(self)
        if not self.max_turn <= self.lattice.n_headings // 2:
            raise InvalidArgument(
                f"LibraryConfig.max_turn must be in [0, n_headings / 2], got {self.max_turn}"
                f" (n_headings {self.lattice.n_headings})"
            )
        if self.lattice.speeds[-1] > self.model.v_max:
            raise InvalidArgument(
                f"lattice speed {self.lattice.speeds[-1]} exceeds v_max {self.model.v_max}"
            )

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready dictionary."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> LibraryConfig:
        """Inverse of :meth:`to_dict`.

        Examples
        --------
        >>> c = LibraryConfig(rest_radius=2.0)
        >>> LibraryConfig.from_dict(c.to_dict()) == c
        True
        """
        d = dict(data)
        d["model"] = UnicycleModel(**d["model"])
        lat = dict(d["lattice"])
        lat["speeds"] = tuple(lat["speeds"])
        d["lattice"] = LatticeSpec(**lat)
        return cls(**d)

    def digest(self) -> str:
        """Short hash of the configuration (cache file names)."""
        text = json.dumps(self.to_dict(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


# ---------------------------------------------------------------- the model
def _step(state: Any, a: Any, alpha: Any, h: Any, cos: Any, sin: Any) -> tuple[Any, ...]:
    """Exact step of the model over a duration ``h`` with constant (a, alpha).

    Written once for numpy arrays and CasADi expressions alike (``cos``/``sin``
    from either); ``state`` is the tuple ``(x, y, theta, v, omega)``.
    """
    x, y, th, v, w = state
    sx = 0.0
    sy = 0.0
    for c, wt in zip(_GL_NODES.tolist(), _GL_WEIGHTS.tolist()):
        t = c * h
        ang = th + w * t + 0.5 * alpha * t * t
        speed = v + a * t
        sx = sx + wt * speed * cos(ang)
        sy = sy + wt * speed * sin(ang)
    return (
        x + h * sx,
        y + h * sy,
        th + w * h + 0.5 * alpha * h * h,
        v + a * h,
        w + alpha * h,
    )


def integrate_controls(
    start: ArrayLike, controls: ArrayLike, duration: float, substeps: int = 1
) -> NDArray[np.float64]:
    """States of the model under piecewise-constant controls, exactly (see the module docstring).

    Parameters
    ----------
    start : array_like, shape (5,)
        ``(x, y, theta, v, omega)`` at time 0.
    controls : array_like, shape (N, 2)
        ``(a, alpha)`` on each of ``N`` equal intervals.
    duration : float
        Total duration ``T``.
    substeps : int
        Samples per interval: the result has ``N * substeps + 1`` rows, each
        sample computed from its interval's first knot in one step.

    Returns
    -------
    ndarray, shape (N * substeps + 1, 5)

    Examples
    --------
    >>> s = integrate_controls([0, 0, 0, 0, 0], [[0.2, 0.0], [-0.2, 0.0]], 2.0)
    >>> s[:, [0, 3]].round(12).tolist()
    [[0.0, 0.0], [0.1, 0.2], [0.2, 0.0]]
    """
    u = np.asarray(controls, dtype=np.float64).reshape(-1, 2)
    n = len(u)
    h = float(duration) / n
    knots = np.empty((n + 1, 5))
    knots[0] = np.asarray(start, dtype=np.float64).reshape(5)
    for k in range(n):
        knots[k + 1] = _step(tuple(knots[k]), u[k, 0], u[k, 1], h, np.cos, np.sin)
    if substeps == 1:
        return knots
    frac = np.arange(substeps) / substeps
    base = np.repeat(knots[:-1], substeps, axis=0)
    a = np.repeat(u[:, 0], substeps)
    al = np.repeat(u[:, 1], substeps)
    dt = np.tile(frac, n) * h
    out = _step(tuple(base.T), a, al, dt, np.cos, np.sin)
    return np.vstack([np.column_stack(out), knots[-1:]])


def _limits_ok(knots: NDArray[np.float64], controls: NDArray[np.float64], m: UnicycleModel) -> bool:
    """Whether knots (K, 5) and controls (N, 2) respect the model's limits (to round-off)."""
    tol = LIMIT_TOLERANCE
    v, w = knots[:, 3], knots[:, 4]
    return bool(
        np.all(v <= m.v_max + tol)
        and np.all(v >= m.v_min - tol)
        and np.all(np.abs(w) <= m.omega_max + tol)
        and np.all(np.abs(controls[:, 0]) <= m.a_max)
        and np.all(np.abs(controls[:, 1]) <= m.alpha_max)
    )


# ---------------------------------------------------------------- symmetry
def _heading_permutations(lattice: LatticeSpec) -> NDArray[np.int64]:
    """(8, n_headings): the heading index each D4 element maps each heading to."""
    vec = lattice.heading_vectors
    lookup = {tuple(v): k for k, v in enumerate(vec.tolist())}
    return np.array([[lookup[tuple(g @ v)] for v in vec.tolist()] for g in _D4], dtype=np.int64)


def _wrap_steps(dk: NDArray[np.int64] | int, n: int) -> Any:
    """Heading-index difference wrapped to (-n/2, n/2]."""
    return (np.asarray(dk) + n // 2 - 1) % n - n // 2 + 1


def enumerate_targets(config: LibraryConfig) -> NDArray[np.int64]:
    """All primitive keys of the neighbourhood (see the module docstring).

    Returns
    -------
    ndarray of int, shape (P, 6)
        Rows ``(start_heading, start_speed, di, dj, end_heading, end_speed)``.

    Examples
    --------
    >>> keys = enumerate_targets(LibraryConfig(lattice=LatticeSpec(n_headings=4, speeds=(0.0,)),
    ...                                        rest_radius=1.0, max_turn=0))
    >>> keys[keys[:, 0] == 0].tolist()  # from heading +x: one step ahead, three turns
    [[0, 0, 0, 0, 1, 0], [0, 0, 0, 0, 2, 0], [0, 0, 0, 0, 3, 0], [0, 0, 1, 0, 0, 0]]
    """
    lat, nh = config.lattice, config.lattice.n_headings
    vec = lat.heading_vectors
    r = math.ceil(max(config.rest_radius, config.move_radius))
    di, dj = np.meshgrid(np.arange(-r, r + 1), np.arange(-r, r + 1), indexing="ij")
    d = np.column_stack([di.ravel(), dj.ravel()])
    dist = np.hypot(d[:, 0], d[:, 1])
    speeds = np.asarray(lat.speeds)
    rows = []
    for ka in range(nh):
        for kb in range(nh):
            dk = int(_wrap_steps(kb - ka, nh))
            ahead = (d @ vec[ka] > 0) & (d @ vec[kb] > 0)
            for va in range(lat.n_speeds):
                for vb in range(lat.n_speeds):
                    rest = va == 0 and vb == 0
                    need = abs(speeds[vb] ** 2 - speeds[va] ** 2) / (2 * config.model.a_max)
                    radius = config.rest_radius if rest else config.move_radius
                    ok = ahead & (dist <= radius + 1e-9) & (dist * lat.spacing >= need - 1e-12)
                    ok &= abs(dk) <= config.max_turn
                    for i, j in d[ok].tolist():
                        rows.append((ka, va, i, j, kb, vb))
                    if rest and dk != 0:
                        rows.append((ka, va, 0, 0, kb, vb))  # turn on the spot
    keys = np.array(sorted(set(rows)), dtype=np.int64).reshape(-1, 6)
    return keys


def _transform_keys(keys: NDArray[np.int64], g: int, perm: NDArray[np.int64]) -> NDArray[np.int64]:
    """Image of primitive keys (P, 6) under D4 element ``g``."""
    out = keys.copy()
    out[:, 0] = perm[g][keys[:, 0]]
    out[:, 4] = perm[g][keys[:, 4]]
    out[:, 2:4] = keys[:, 2:4] @ _D4[g].T
    return out


def _orbit_representatives(keys: NDArray[np.int64], lattice: LatticeSpec) -> NDArray[np.int64]:
    """The smallest key (lexicographic) of each D4 orbit of ``keys``."""
    perm = _heading_permutations(lattice)
    images = np.stack([_transform_keys(keys, g, perm) for g in range(8)])  # (8, P, 6)
    # lexicographic minimum over the 8 images of every key
    best = images[0].copy()
    for g in range(1, 8):
        cand = images[g]
        diff = cand != best
        first = np.argmax(diff, axis=1)
        rows = np.arange(len(keys))
        smaller = diff.any(axis=1) & (cand[rows, first] < best[rows, first])
        best[smaller] = cand[smaller]
    return np.unique(best, axis=0)


# ---------------------------------------------------------------------- OCP
