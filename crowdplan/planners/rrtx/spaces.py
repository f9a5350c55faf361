"""State spaces of RRTX: the plane (x, y) and space-time (x, y, t).

The RRTX tree (:class:`crowdplan.planners.rrtx.tree.RRTX`) is generic: everything that
depends on what a state *is* lives in a small space object,

====================  ======================================================================
``dim``               state dimension (2 or 3)
``key(X)``            coordinates of the spatial index and of the ball metric
``sample(rng)``       a random state in the useful part of the space, or None
``steer(a, b, d)``    ``b`` saturated to key-distance ``d`` from ``a``
``state_free(x)``     whether a state is valid on the static map
``admissible(A,B)``   kinematic admissibility of the straight edges ``A -> B``
``edges_valid(A,B)``  admissible and collision-free on the static map
``edge_costs(A,B)``   ``(cost, people_sensitive)``, vectorised over edges
``edge_parts(A,B)``   the cost split into its parts (for reporting)
``cost_lower_bound``  a cheap ``(A, B)`` bound at most ``edge_costs``' cost (``-inf``: none)
``measure()``         volume of the key space (for the radius constant gamma)
====================  ======================================================================

Edge ``A -> B`` is the direction *towards the goal*: in space-time ``B`` is later than
``A``. Why these spaces, their costs and what the space-time sampler favours:
``docs/design/rrtx.md``, "Spaces and the people cost".
"""

from __future__ import annotations

import copy
import functools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from crowdplan.core import InvalidArgument
from crowdplan.core.fields import positive, validate
from crowdplan.costmaps.people_cost import PeopleCost
from crowdplan.maps.collision import DiscChecker
from crowdplan.maps.grid import OccupancyGrid, UnknownPolicy
from crowdplan.maps.traversal import segment_integrals

__all__ = ["PlaneSpace", "SpaceTimeSpace"]

# What SpaceTimeSpace.at may replace: the moment a space plans at.
_MOMENT = ("t_now", "t_max", "start_xy", "people_cost", "cost_bound")


@dataclass(eq=False)
class _MapPart:
    """What both spaces share: the map, the disc checker, uniform free-space sampling."""

    grid: OccupancyGrid
    robot_radius: float = 0.0
    unknown: UnknownPolicy = "occupied"
    checker: DiscChecker = field(init=False, repr=False)
    _free_fraction: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.checker = DiscChecker(self.grid, self.robot_radius, self.unknown)
        self._free_fraction = float(np.mean(~self.checker.blocked))

    def _sample_xy(self, rng: np.random.Generator, tries: int = 64) -> NDArray[np.float64] | None:
        xmin, ymin, xmax, ymax = self.grid.bounds()
        pts = rng.uniform([xmin, ymin], [xmax, ymax], size=(tries, 2))
        free = self.checker.poses_free(pts)
        hits = np.flatnonzero(free)
        return pts[hits[0]] if len(hits) else None

    def free_area(self) -> float:
        """Area of the cells where the robot's centre may be, m^2."""
        w, h = self.grid.size_m
        return max(w * h * self._free_fraction, 1e-9)


@dataclass(eq=False)
class PlaneSpace(_MapPart):
    """States ``(x, y)``; edge cost = length + integral of a per-metre cost layer.

    Examples
    --------
    >>> import numpy as np
    >>> grid = OccupancyGrid(np.zeros((10, 10), np.int8), 0.1)
    >>> space = PlaneSpace(grid, robot_radius=0.05)
    >>> cost, sensitive = space.edge_costs(np.array([[0.2, 0.2]]), np.array([[0.5, 0.6]]))
    >>> cost.round(6).tolist(), sensitive.tolist()
    ([0.5], [False])
    """

    cost_layer: NDArray[np.float64] | None = None
    dim: int = field(default=2, init=False)

    def key(self, X: NDArray[np.float64]) -> NDArray[np.float64]:
        """Index coordinates: the position itself."""
        return np.asarray(X, dtype=float)[..., :2]

    def sample(self, rng: np.random.Generator) -> NDArray[np.float64] | None:
        """A uniform free position (None if 64 draws all hit obstacles)."""
        return self._sample_xy(rng)

    def steer(self, a: NDArray, b: NDArray, delta: float) -> NDArray[np.float64]:
        """``saturate``: ``b`` moved towards ``a`` until it is at most ``delta`` away."""
        d = float(np.hypot(*(b - a)))
        return b.copy() if d <= delta else a + (b - a) * (delta / d)

    def state_free(self, x: NDArray) -> bool:
        """Whether the disc at ``x`` is free on the static map."""
        return bool(self.checker.poses_free(x[None, :2])[0])

    def admissible(self, A: NDArray, B: NDArray) -> NDArray[np.bool_]:
        """Any straight motion between distinct points is admissible."""
        return np.any(A[:, :2] != B[:, :2], axis=1)

    def edges_valid(self, A: NDArray, B: NDArray) -> NDArray[np.bool_]:
        """Admissible and collision-free on the static map."""
        ok = self.admissible(A, B)
        if ok.any():
            ok[ok] = self.checker.segments_free(A[ok], B[ok])
        return ok

    def edge_parts(self, A: NDArray, B: NDArray) -> dict[str, NDArray[np.float64]]:
        """``length`` (m) and ``crowd`` (integral of the per-metre layer) of each edge."""
        length = np.hypot(*(B[:, :2] - A[:, :2]).T)
        crowd = np.zeros(len(A))
        if self.cost_layer is not None and len(A):
            uv0, uv1 = self.grid.world_to_grid(A[:, :2]), self.grid.world_to_grid(B[:, :2])
            crowd = segment_integrals(self.cost_layer, uv0, uv1) * self.grid.resolution
        return {"length": length, "crowd": crowd}

    def edge_costs(self, A: NDArray, B: NDArray) -> tuple[NDArray, NDArray[np.bool_]]:
        """Cost ``length + crowd``; no edge depends on people."""
        return self.parts_cost(self.edge_parts(A, B))

    def parts_cost(self, parts: dict[str, NDArray]) -> tuple[NDArray, NDArray[np.bool_]]:
        """:meth:`edge_costs` from :meth:`edge_parts`' output."""
        return parts["length"] + parts["crowd"], np.zeros(len(parts["length"]), dtype=bool)

    def cost_lower_bound(self, A: NDArray, B: NDArray) -> NDArray[np.float64]:
        """The length, computed as :meth:`edge_parts` does: no edge costs less while the
        cost layer is nowhere negative (else ``-inf``, no bound)."""
        if self._layer_negative:
            return np.full(len(A), -np.inf)
        return np.hypot(*(B[:, :2] - A[:, :2]).T)

    @functools.cached_property
    def _layer_negative(self) -> bool:
        return self.cost_layer is not None and bool(np.any(self.cost_layer < 0))

    def measure(self) -> float:
        """Free area, m^2."""
        return self.free_area()


@dataclass(eq=False)
class SpaceTimeSpace(_MapPart):
    """States ``(x, y, t)``; edges go forward in time at no more than ``v_max``.

    Edge cost (seconds) = ``duration + w_pred * integral(P) + w_prox * integral(proxemic)``.
    The key of a state is ``(x, y, v_max t)``, so a full-speed edge spans as
    much time as space in the ball metric.

    Besides the map and the cost, a space holds the moment it plans at: the clock
    ``t_now``, the window's end ``t_max``, the robot's position ``start_xy``, the people
    cost in use and the best known cost ``cost_bound`` (a hint for the sampler). The
    planners never change them in a space they have handed out: :meth:`at` makes the space
    of another moment (a shallow copy that shares the map part), so a returned path keeps
    the space it was costed in.

    Examples
    --------
    >>> import numpy as np
    >>> grid = OccupancyGrid(np.zeros((20, 20), np.int8), 0.1)
    >>> st = SpaceTimeSpace(grid, v_max=0.5)
    >>> A = np.array([[0.5, 0.5, 0.0], [0.5, 0.5, 0.0], [0.5, 0.5, 1.0]])
    >>> B = np.array([[1.0, 0.5, 1.0], [1.5, 0.5, 1.0], [0.5, 0.5, 0.0]])
    >>> st.admissible(A, B).tolist()   # at v_max; too fast; backwards in time
    [True, False, False]
    >>> later = st.at(t_now=2.0, t_max=30.0)
    >>> (later.t_now, st.t_now), later.checker is st.checker
    ((2.0, 0.0), True)
    """

    v_max: float = positive(0.55, finite=False)
    people_cost: PeopleCost | None = None
    prediction_weight: float = 10.0
    proxemic_weight: float = 1.0
    t_now: float = 0.0
    t_max: float = 60.0
    start_xy: NDArray[np.float64] | None = None
    goal_xy: NDArray[np.float64] | None = None
    cost_bound: float = math.inf
    dim: int = field(default=3, init=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        validate(self)

    def key(self, X: NDArray[np.float64]) -> NDArray[np.float64]:
        """Index coordinates ``(x, y, v_max t)``."""
        X = np.asarray(X, dtype=float)
        return np.concatenate([X[..., :2], self.v_max * X[..., 2:3]], axis=-1)

    def at(self, **moment: Any) -> SpaceTimeSpace:
        """This space at another moment: a shallow copy with some of ``t_now``, ``t_max``,
        ``start_xy``, ``people_cost`` and ``cost_bound`` replaced; the map part (grid, disc
        checker) and the cost's weights are shared, not rebuilt."""
        unknown = sorted(set(moment) - set(_MOMENT))
        if unknown:
            raise InvalidArgument(f"SpaceTimeSpace.at takes {', '.join(_MOMENT)}, got {unknown}")
        new = copy.copy(self)
        for name, value in moment.items():
            setattr(new, name, value)
        return new

    def with_cost_bound(self, cost: float) -> SpaceTimeSpace:
        """This space knowing the best path cost from the robot now: no better path reaches
        the goal after ``t_now + cost`` (travel time is part of every cost), so
        :meth:`sample` samples before it."""
        return self.at(cost_bound=float(cost))

    def sample(self, rng: np.random.Generator) -> NDArray[np.float64] | None:
        """A free position, then a time in the double cone (reachable from the robot now,
        able to reach the goal before ``t_max`` and before ``t_now + cost_bound``);
        None if the cone is empty there.

        The time is ``lo + (hi - lo) u^2`` with ``u`` uniform: denser near the earliest
        reachable time. Travel time is part of every cost, so good paths run near top
        speed, and their states lie near the lower face of the cone, where uniform
        times put few samples. The density, ``1 / (2 sqrt(s))`` on the unit interval, stays
        at least half the uniform one everywhere, so every part of the cone is still
        sampled (what the asymptotic optimality of RRT-type planners asks of a sampler).
        """
        p = self._sample_xy(rng)
        if p is None:
            return None
        lo, hi = self.t_now, min(self.t_max, self.t_now + self.cost_bound)
        if self.start_xy is not None:
            lo += float(np.hypot(*(p - self.start_xy))) / self.v_max
        if self.goal_xy is not None:
            hi -= float(np.hypot(*(p - self.goal_xy))) / self.v_max
        if hi <= lo:
            return None
        return np.array([p[0], p[1], lo + (hi - lo) * rng.uniform() ** 2])

    def steer(self, a: NDArray, b: NDArray, delta: float) -> NDArray[np.float64]:
        """``saturate`` in the key metric (keeps the speed of the segment ``a -> b``)."""
        ka, kb = self.key(a), self.key(b)
        d = float(np.linalg.norm(kb - ka))
        return b.copy() if d <= delta else a + (b - a) * (delta / d)

    def state_free(self, x: NDArray) -> bool:
        """Whether the disc at ``x[:2]`` is free on the static map."""
        return bool(self.checker.poses_free(x[None, :2])[0])

    def admissible(self, A: NDArray, B: NDArray) -> NDArray[np.bool_]:
        """``dt > 0`` and ``|dp| <= v_max dt`` (exact float comparison)."""
        dt = B[:, 2] - A[:, 2]
        dp = np.hypot(B[:, 0] - A[:, 0], B[:, 1] - A[:, 1])
        return (dt > 0) & (dp <= self.v_max * dt)

    def edges_valid(self, A: NDArray, B: NDArray) -> NDArray[np.bool_]:
        """Admissible and collision-free on the static map."""
        ok = self.admissible(A, B)
        if ok.any():
            ok[ok] = self.checker.segments_free(A[ok, :2], B[ok, :2])
        return ok

    def edge_parts(self, A: NDArray, B: NDArray) -> dict[str, NDArray[np.float64]]:
        """``duration`` (s), ``length`` (m), ``prediction`` and ``proxemic`` integrals (s)."""
        duration = B[:, 2] - A[:, 2]
        length = np.hypot(B[:, 0] - A[:, 0], B[:, 1] - A[:, 1])
        if self.people_cost is None:
            pred = prox = np.zeros(len(A))
        else:
            pred, prox = self.people_cost.integrals(A, B)
        return {"duration": duration, "length": length, "prediction": pred, "proxemic": prox}

    def edge_costs(self, A: NDArray, B: NDArray) -> tuple[NDArray, NDArray[np.bool_]]:
        """Travel time plus the weighted people integrals; sensitive where those are > 0."""
        return self.parts_cost(self.edge_parts(A, B))

    def parts_cost(self, parts: dict[str, NDArray]) -> tuple[NDArray, NDArray[np.bool_]]:
        """:meth:`edge_costs` from :meth:`edge_parts`' output."""
        people = self.prediction_weight * parts["prediction"] + (
            self.proxemic_weight * parts["proxemic"]
        )
        return parts["duration"] + people, people > 0

    def cost_lower_bound(self, A: NDArray, B: NDArray) -> NDArray[np.float64]:
        """The duration: no edge costs less while both weights are >= 0 (else ``-inf``)."""
        if self.prediction_weight < 0 or self.proxemic_weight < 0:
            return np.full(len(A), -np.inf)
        return B[:, 2] - A[:, 2]

    def measure(self) -> float:
        """Free area times the scaled time window, m^3."""
        return self.free_area() * self.v_max * max(self.t_max - self.t_now, 1e-9)
