"""State spaces for :mod:`crowdplan.planners.rrtx`: the plane (x, y) and space-time (x, y, t).

The RRTX core (:class:`crowdplan.planners.rrtx.RRTX`) is generic: everything
that depends on what a state *is* lives in a small space object,

===================  ==========================================================
``dim``              state dimension (2 or 3)
``key(X)``           coordinates of the spatial index and of the ball metric
``sample(rng)``      a random state in the useful part of the space, or None
``steer(a, b, d)``   ``b`` saturated to key-distance ``d`` from ``a``
``state_free(x)``    whether a state is valid on the static map
``admissible(A,B)``  kinematic admissibility of the straight edges ``A -> B``
``edges_valid(A,B)`` admissible and collision-free on the static map
``edge_costs(A,B)``  ``(cost, people_sensitive)``, vectorised over edges
``edge_parts(A,B)``  the cost split into its parts (for reporting)
``hits_disc``        whether edges pass through a disc obstacle
``measure()``        volume of the key space (for the radius constant gamma)
===================  ==========================================================

Edge ``A -> B`` is the direction *towards the goal*: in space-time ``B`` is
later than ``A``.

Spatial index
-------------
:class:`GridIndex` is a uniform bucket hash on the key coordinates with a
cell side equal to the largest query radius (the saturation distance
``delta``), so a ball query reads at most ``3^dim`` buckets, insertion and
deletion (pruning of past states) are O(1), and nothing is ever rebuilt. A
``scipy.spatial.cKDTree`` is static: rebuilding it per insertion is
O(n log n), and a rebuilt tree plus a buffer still needs a second structure
for deletions (``reference/algorithms.md`` section 2.7, pitfall 8).

Space-time costs
----------------
:class:`PeopleCost` integrates, along a straight edge ``(p_a, t_a) -> (p_b,
t_b)``, the predicted probability that the robot's disc overlaps someone
(exactly :class:`crowdplan.costmaps.predicted.PredictedOccupancy`: linear
model, observed speed, continuous noise, people independent, times clamped
to the prediction horizon) and the proxemic cost (Kirby's Gaussian,
:func:`crowdplan.costmaps.proxemics.proxemic_cost`, evaluated at each
person's predicted mean, maximum over people, ``reference/algorithms.md``
section 5.4). Both integrals use the midpoint rule on ``ceil(dt / cost_dt)``
equal pieces, so the cost is additive over edges, as RRTX needs.

People far from an edge are skipped with *rigorous* upper bounds, not a
heuristic distance: the disc lies in the square of half-side ``R`` aligned
with the person's covariance axes, so the overlap probability is at most
``Phi_c(z_long) Phi_c(z_lat)`` with ``z = (min |offset| - R) / sigma_max`` per
axis over the edge's time window (the offsets are piecewise linear in time,
the variances grow with time). A pair is skipped when the bound is below
``probability_floor`` (default ``1e-4``; ``0`` keeps every pair whose bound
exceeds ``1e-15``, which matches ``PredictedOccupancy`` to rounding). The
proxemic Gaussian is bounded the same way by ``proxemic_cutoff``, and values
below the cutoff count as 0.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import ndtr, ndtri

from crowdplan.core import InvalidArgument
from crowdplan.costmaps.proxemics import PersonalSpace, proxemic_cost
from crowdplan.humans.occupancy import disc_overlap_probability
from crowdplan.humans.prediction import LinearHumanModel
from crowdplan.humans.state import Pedestrians
from crowdplan.maps.collision import DiscChecker
from crowdplan.maps.grid import OccupancyGrid, UnknownPolicy
from crowdplan.maps.traversal import segment_integrals

__all__ = ["GridIndex", "PeopleCost", "PlaneSpace", "SpaceTimeSpace"]

# Below this bound a pair's overlap probability is rounding noise (Phi_c(8) ~ 6e-16).
_NEGLIGIBLE = 1e-15


class GridIndex:
    """Uniform bucket hash of points (ids with key coordinates), with insertion and deletion.

    Examples
    --------
    >>> import numpy as np
    >>> keys = np.array([[0.0, 0.0], [0.5, 0.0], [3.0, 3.0]])
    >>> index = GridIndex(cell=1.0, dim=2)
    >>> for i, k in enumerate(keys):
    ...     index.insert(i, k)
    >>> sorted(index.ball([0.1, 0.0], 0.6, keys).tolist())
    [0, 1]
    >>> index.remove(1, keys[1]); index.ball([0.1, 0.0], 0.6, keys).tolist()
    [0]
    """

    def __init__(self, cell: float, dim: int) -> None:
        if not cell > 0:
            raise InvalidArgument(f"index cell must be > 0, got {cell!r}")
        self.cell = float(cell)
        self.dim = int(dim)
        self._buckets: dict[tuple[int, ...], set[int]] = {}

    def _cell(self, key: ArrayLike) -> tuple[int, ...]:
        return tuple(int(c) for c in np.floor(np.asarray(key, dtype=float) / self.cell))

    def insert(self, i: int, key: ArrayLike) -> None:
        """Add point ``i`` at ``key``."""
        self._buckets.setdefault(self._cell(key), set()).add(int(i))

    def remove(self, i: int, key: ArrayLike) -> None:
        """Remove point ``i`` (which must have been inserted at ``key``)."""
        cell = self._cell(key)
        bucket = self._buckets[cell]
        bucket.discard(int(i))
        if not bucket:
            del self._buckets[cell]

    def box(self, lo: ArrayLike, hi: ArrayLike) -> NDArray[np.int64]:
        """Ids in every bucket overlapping the box ``[lo, hi]`` (a superset of the points in it)."""
        lo_c = np.floor(np.asarray(lo, dtype=float) / self.cell)
        hi_c = np.floor(np.asarray(hi, dtype=float) / self.cell)
        span = np.maximum(hi_c - lo_c + 1, 0)
        ids: list[int] = []
        if float(np.prod(span)) > len(self._buckets):
            # A huge box: reading the occupied buckets is cheaper than enumerating cells.
            for cell, bucket in self._buckets.items():
                c = np.asarray(cell)
                if np.all(c >= lo_c) and np.all(c <= hi_c):
                    ids.extend(bucket)
        else:
            ranges = [range(int(a), int(b) + 1) for a, b in zip(lo_c, hi_c)]
            for cell in _product(ranges):
                bucket = self._buckets.get(cell)
                if bucket:
                    ids.extend(bucket)
        return np.fromiter(ids, dtype=np.int64, count=len(ids))

    def ball(
        self, centre: ArrayLike, radius: float, keys: NDArray[np.float64]
    ) -> NDArray[np.int64]:
        """Ids within Euclidean ``radius`` of ``centre``; ``keys[i]`` is the key of id ``i``."""
        c = np.asarray(centre, dtype=float)
        ids = self.box(c - radius, c + radius)
        if len(ids) == 0:
            return ids
        d2 = np.sum((keys[ids] - c) ** 2, axis=1)
        return ids[d2 <= radius * radius]

    def __len__(self) -> int:
        return sum(len(b) for b in self._buckets.values())


def _product(ranges: list[range]) -> Iterable[tuple[int, ...]]:
    if not ranges:
        yield ()
        return
    for head in ranges[0]:
        for tail in _product(ranges[1:]):
            yield (head, *tail)


def _point_segment_distance(
    a: NDArray[np.float64], b: NDArray[np.float64], c: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Distance from point ``c`` (2,) to each segment ``a[i] -> b[i]`` (n, 2)."""
    ab = b - a
    L2 = np.sum(ab * ab, axis=1)
    s = np.where(L2 > 0, np.sum((c - a) * ab, axis=1) / np.where(L2 > 0, L2, 1.0), 0.0)
    s = np.clip(s, 0.0, 1.0)
    closest = a + s[:, None] * ab
    return np.hypot(closest[:, 0] - c[0], closest[:, 1] - c[1])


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

    def hits_disc(
        self, A: NDArray, B: NDArray, centre: ArrayLike, radius: float
    ) -> NDArray[np.bool_]:
        """Whether the robot's disc along each edge overlaps the disc obstacle (x, y, radius)."""
        c = np.asarray(centre, dtype=float)[:2]
        d = _point_segment_distance(A[:, :2], B[:, :2], c)
        return d < radius + self.robot_radius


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
        parts = self.edge_parts(A, B)
        return parts["length"] + parts["crowd"], np.zeros(len(A), dtype=bool)

    def measure(self) -> float:
        """Free area, m^2."""
        return self.free_area()


# ------------------------------------------------------------------ people
@dataclass(frozen=True, eq=False)
class PeopleCost:
    """Integrals of predicted collision probability and proxemic cost along space-time edges.

    Parameters
    ----------
    people : Pedestrians
        The crowd observed at ``t0``.
    t0 : float
        Observation time, s.
    robot_radius : float
        Radius of the robot's disc, m.
    horizon : float
        Prediction horizon, s; later times use the prediction at ``t0 + horizon``.
    cost_dt : float
        Integration step, s (midpoint rule, ``ceil(dt / cost_dt)`` pieces per edge).
    probability_floor : float
        People whose overlap probability is provably below this are skipped.
    proxemic_cutoff : float
        Proxemic values below this count as 0.
    model : LinearHumanModel
        The prediction model (continuous noise, observed speed by default).
    space : PersonalSpace
        Proxemic parameters.

    Examples
    --------
    >>> import numpy as np
    >>> crowd = Pedestrians([1], [[2.0, 0.0]], [[-1.0, 0.0]])
    >>> pc = PeopleCost(crowd, t0=0.0, robot_radius=0.3)
    >>> A = np.array([[0.0, 0.0, 0.0], [0.0, 3.0, 0.0]])   # (x, y, t)
    >>> B = np.array([[0.5, 0.0, 2.0], [0.5, 3.0, 2.0]])   # 2 s each, head-on / 3 m aside
    >>> pred, prox = pc.integrals(A, B)
    >>> pred.round(2).tolist(), bool(prox[0] > prox[1] > 0)
    ([0.71, 0.0], True)
    """

    people: Pedestrians
    t0: float
    robot_radius: float
    horizon: float = 5.0
    cost_dt: float = 0.1
    probability_floor: float = 1e-4
    proxemic_cutoff: float = 1e-3
    model: LinearHumanModel = field(
        default_factory=lambda: LinearHumanModel(speed="observed", noise="continuous")
    )
    space: PersonalSpace = field(default_factory=PersonalSpace)

    def __post_init__(self) -> None:
        if self.model.noise != "continuous":
            raise InvalidArgument("PeopleCost needs a model with noise='continuous' (any times)")
        if not (self.cost_dt > 0 and self.horizon > 0):
            raise InvalidArgument("cost_dt and horizon must be > 0")
        if not (0 <= self.probability_floor < 1 and 0 <= self.proxemic_cutoff < 1):
            raise InvalidArgument("probability_floor and proxemic_cutoff must be in [0, 1)")

    # -- per-person geometry -------------------------------------------------
    def _frames(self) -> tuple[NDArray, NDArray, NDArray]:
        """Unit heading ``e`` and normal ``n`` per person, and whether they walk."""
        speeds = self.people.speeds
        moving = speeds >= max(self.model.speed_threshold, np.finfo(float).tiny)
        e = np.tile([1.0, 0.0], (len(self.people), 1))
        e[moving] = self.people.velocities[moving] / speeds[moving, None]
        n = np.column_stack([-e[:, 1], e[:, 0]])
        return e, n, moving

    def _axis_std(self, tau: NDArray) -> tuple[NDArray, NDArray]:
        """Standard deviations along (heading, normal) at clamped times ``tau`` (K,): (K, N)."""
        pred = self.model.predict(self.people, times=tau)
        e, n, _ = self._frames()
        cov = pred.covariances
        var_e = np.einsum("ni,knij,nj->kn", e, cov, e)
        var_n = np.einsum("ni,knij,nj->kn", n, cov, n)
        return np.sqrt(var_e), np.sqrt(var_n)

    def _proxemic_spread(self) -> NDArray[np.float64]:
        """The widest of each person's proxemic spreads (front, side, rear), m."""
        return np.maximum.reduce(self.space.spreads(self.people.speeds))

    def _tau(self, t: ArrayLike) -> NDArray[np.float64]:
        return np.clip(np.asarray(t, dtype=float) - self.t0, 0.0, self.horizon)

    def _min_offsets(self, A: NDArray, B: NDArray) -> tuple[NDArray, NDArray]:
        """Least |offset| along heading and normal, robot minus predicted mean: (E, N) each.

        The offset is linear in time on ``[t_a, t_c]`` and ``[t_c, t_b]``, where
        ``t_c`` is the end of the prediction horizon clamped into the edge.
        """
        e, n, _ = self._frames()
        ta, tb = A[:, 2], B[:, 2]
        tc = np.clip(self.t0 + self.horizon, ta, tb)
        dt = np.where(tb > ta, tb - ta, 1.0)
        xc = A[:, :2] + ((tc - ta) / dt)[:, None] * (B[:, :2] - A[:, :2])
        pos, vel = self.people.positions, self.people.velocities

        def rel(x: NDArray, t: NDArray) -> NDArray:  # (E, N, 2)
            mu = pos[None] + self._tau(t)[:, None, None] * vel[None]
            return x[:, None, :] - mu

        ra, rc, rb = rel(A[:, :2], ta), rel(xc, tc), rel(B[:, :2], tb)
        out = []
        for axis in (e, n):
            fa, fc, fb = (np.sum(r * axis[None], axis=-1) for r in (ra, rc, rb))
            out.append(np.minimum(_piece_min(fa, fc), _piece_min(fc, fb)))
        return out[0], out[1]

    def _near(self, A: NDArray, B: NDArray) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
        """Which (edge, person) pairs may contribute to each integral: (E, N) masks."""
        d_e, d_n = self._min_offsets(A, B)
        s_e, s_n = self._axis_std(self._tau(B[:, 2]))  # variances never shrink with time
        R = self.robot_radius + self.people.radii[None]
        bound = _tail(d_e - R, s_e) * _tail(d_n - R, s_n)
        near_p = bound >= max(self.probability_floor, _NEGLIGIBLE)
        # The proxemic Gaussian decides "walking" by its own speed rule, so bound it
        # isotropically with its widest spread (frame-free: |d|^2 >= d_e^2 + d_n^2).
        s_max = self._proxemic_spread()[None]
        prox_bound = np.exp(-0.5 * (d_e**2 + d_n**2) / s_max**2)
        near_x = prox_bound >= max(self.proxemic_cutoff, _NEGLIGIBLE)
        return near_p, near_x

    # -- the integrals -------------------------------------------------------
    def samples(self, A: NDArray, B: NDArray) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """Midpoint samples: ``(edge index, points (S, 2), times (S,), weights (S,))``."""
        dt = B[:, 2] - A[:, 2]
        k = np.maximum(1, np.ceil(dt / self.cost_dt - 1e-9)).astype(np.int64)
        seg = np.repeat(np.arange(len(A)), k)
        first = np.repeat(np.cumsum(k) - k, k)
        frac = (np.arange(len(seg)) - first + 0.5) / k[seg]
        pts = A[seg, :2] + frac[:, None] * (B[seg, :2] - A[seg, :2])
        ts = A[seg, 2] + frac * dt[seg]
        return seg, pts, ts, dt[seg] / k[seg]

    def integrals(self, A: ArrayLike, B: ArrayLike) -> tuple[NDArray, NDArray]:
        """``(prediction, proxemic)`` integrals (s) of the edges ``A[i] -> B[i]`` (E, 3)."""
        A = np.asarray(A, dtype=float).reshape(-1, 3)
        B = np.asarray(B, dtype=float).reshape(-1, 3)
        pred_int, prox_int = np.zeros(len(A)), np.zeros(len(A))
        if len(A) == 0 or len(self.people) == 0:
            return pred_int, prox_int
        near_p, near_x = self._near(A, B)
        edges = np.flatnonzero(near_p.any(1) | near_x.any(1))
        if len(edges) == 0:
            return pred_int, prox_int
        seg, pts, ts, w = self.samples(A[edges], B[edges])
        tau_u, k_of = np.unique(self._tau(ts), return_inverse=True)
        pred = self.model.predict(self.people, times=tau_u)
        s, i = np.nonzero(near_p[edges][seg])
        if len(s):
            R = self.robot_radius + self.people.radii[i]
            p = disc_overlap_probability(
                pred.means[k_of[s], i], pred.covariances[k_of[s], i], pts[s], R
            )
            log_free = np.zeros(len(seg))
            with np.errstate(divide="ignore"):  # p = 1 -> log 0 -> probability exactly 1
                np.add.at(log_free, s, np.log1p(-p))
            pred_int[edges] = np.bincount(seg, -np.expm1(log_free) * w, minlength=len(edges))
        s, i = np.nonzero(near_x[edges][seg])
        if len(s):
            best = np.zeros(len(seg))
            for person in np.unique(i):
                sel = s[i == person]
                offset = pts[sel] - pred.means[k_of[sel], person]
                f = proxemic_cost(
                    offset, [[0.0, 0.0]], self.people.velocities[person : person + 1], self.space
                )
                f[f < self.proxemic_cutoff] = 0.0
                np.maximum.at(best, sel, f)
            prox_int[edges] = np.bincount(seg, best * w, minlength=len(edges))
        return pred_int, prox_int

    def reach_boxes(
        self, t_from: float, t_to: float, pad_xy: float, pad_t: float, slice_dt: float = 1.0
    ) -> list[tuple[NDArray, NDArray]]:
        """Axis-aligned boxes in (x, y, t) outside which no edge end can have a nonzero cost.

        Each person's reach over time slices of ``slice_dt``: the path of the
        mean, widened by ``R + z sigma`` along each covariance axis (``z``
        from ``probability_floor``) and by the proxemic reach, plus ``pad_xy``
        (longest edge, m) and ``pad_t`` (longest edge duration, s).
        """
        if len(self.people) == 0 or t_to <= t_from:
            return []
        e, n, _ = self._frames()
        z = -ndtri(max(self.probability_floor, _NEGLIGIBLE))
        cut = max(self.proxemic_cutoff, _NEGLIGIBLE)
        prox_reach = self._proxemic_spread() * math.sqrt(-2.0 * math.log(cut))
        t_end = min(t_to, self.t0 + self.horizon)
        cuts = [*np.arange(t_from, t_end, slice_dt).tolist(), t_end]
        spans = list(itertools.pairwise(cuts))
        if t_to > t_end:
            spans.append((t_end, t_to))  # beyond the horizon the prediction is frozen
        R = self.robot_radius + self.people.radii
        boxes = []
        for ta, tb in spans:
            s_e, s_n = self._axis_std(self._tau([tb]))
            long = np.maximum(R + z * s_e[0], prox_reach)
            lat = np.maximum(R + z * s_n[0], prox_reach)
            half = np.abs(e) * long[:, None] + np.abs(n) * lat[:, None] + pad_xy
            mu_a = self.people.positions + self._tau(ta) * self.people.velocities
            mu_b = self.people.positions + self._tau(tb) * self.people.velocities
            lo = np.minimum(mu_a, mu_b) - half
            hi = np.maximum(mu_a, mu_b) + half
            for j in range(len(self.people)):
                boxes.append((np.array([*lo[j], ta - pad_t]), np.array([*hi[j], tb + pad_t])))
        return boxes


def _piece_min(f0: NDArray, f1: NDArray) -> NDArray:
    """Least |f| over a linear piece from ``f0`` to ``f1``."""
    return np.where(f0 * f1 <= 0, 0.0, np.minimum(np.abs(f0), np.abs(f1)))


def _tail(gap: NDArray, std: NDArray) -> NDArray:
    """``P(|N(0, std^2) offset| reaches the disc)`` bound: 1 when ``gap <= 0``, else ``Phi_c``."""
    return np.where(gap <= 0, 1.0, ndtr(-np.maximum(gap, 0.0) / std))


# -------------------------------------------------------------- space-time
@dataclass(eq=False)
class SpaceTimeSpace(_MapPart):
    """States ``(x, y, t)``; edges go forward in time at no more than ``v_max``.

    Edge cost (seconds) = ``duration + w_pred * integral(P) + w_prox * integral(proxemic)``.
    The key of a state is ``(x, y, v_max t)``, so a full-speed edge spans as
    much time as space in the ball metric.

    Examples
    --------
    >>> import numpy as np
    >>> grid = OccupancyGrid(np.zeros((20, 20), np.int8), 0.1)
    >>> st = SpaceTimeSpace(grid, v_max=0.5)
    >>> A = np.array([[0.5, 0.5, 0.0], [0.5, 0.5, 0.0], [0.5, 0.5, 1.0]])
    >>> B = np.array([[1.0, 0.5, 1.0], [1.5, 0.5, 1.0], [0.5, 0.5, 0.0]])
    >>> st.admissible(A, B).tolist()   # at v_max; too fast; backwards in time
    [True, False, False]
    """

    v_max: float = 0.55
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
        if not self.v_max > 0:
            raise InvalidArgument(f"v_max must be > 0, got {self.v_max!r}")

    def key(self, X: NDArray[np.float64]) -> NDArray[np.float64]:
        """Index coordinates ``(x, y, v_max t)``."""
        X = np.asarray(X, dtype=float)
        return np.concatenate([X[..., :2], self.v_max * X[..., 2:3]], axis=-1)

    def set_cost_bound(self, cost: float) -> None:
        """The best known path cost from the robot now: no better path reaches the goal
        after ``t_now + cost`` (travel time is part of every cost), so sample before it."""
        self.cost_bound = float(cost)

    def sample(self, rng: np.random.Generator) -> NDArray[np.float64] | None:
        """A free position, then a time in the double cone (reachable from the robot now,
        able to reach the goal before ``t_max`` and before ``t_now + cost_bound``);
        None if the cone is empty there."""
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
        return np.array([p[0], p[1], rng.uniform(lo, hi)])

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
        parts = self.edge_parts(A, B)
        people = self.prediction_weight * parts["prediction"] + (
            self.proxemic_weight * parts["proxemic"]
        )
        return parts["duration"] + people, people > 0

    def measure(self) -> float:
        """Free area times the scaled time window, m^3."""
        return self.free_area() * self.v_max * max(self.t_max - self.t_now, 1e-9)
