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
``cost_lower_bound`` a cheap ``(A, B)`` bound at most ``edge_costs``' cost (``-inf``: none)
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
query box wider than the occupied buckets (people's reach boxes, obstacle
boxes open in time) is answered by one vectorised comparison over the stored
keys instead of a Python walk over buckets. A ``scipy.spatial.cKDTree`` is
static: rebuilding it per insertion is O(n log n), and a rebuilt tree plus a
buffer still needs a second structure for deletions (``reference/algorithms.md``
section 2.7, pitfall 8).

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
below the cutoff count as 0. The same bound is applied again per midpoint
sample (the offset and spread at that sample), so only pairs that can reach
the floor are integrated.

The per-(sample, person) work runs in one compiled pass (``_integrals_kernel``,
numba) that evaluates, pair by pair, the very expressions of
:func:`crowdplan.humans.occupancy.disc_overlap_probability` (48-point
Gauss-Legendre in the covariance eigenframe; isotropic pairs, where occupancy
calls scipy's non-central chi-square, by a series that agrees with it to
2.5e-13 relative, ``_iso_probability``) and of ``proxemic_cost``, so the
integrals equal the library's models to rounding. Most of its time is the quadrature
of pairs beyond the prediction horizon, where every person is frozen at its
last predicted mean with its widest spread (about 2 m laterally at 5 s).
Two shortcuts keep every edge cost within 1e-12 relative of the plain
evaluation (``tests/test_rrtx_spaces.py``): when the quadrature's window is
the whole disc (always past the horizon), mirrored nodes share their band
term and a split of the density's exponent, and the node factors shared by
every walker at a sample are kept, which halves the ``ndtr`` and ``exp``
calls (:func:`_quadrature_full`); and the
proxemic maximum over people takes the least exponent first and one ``exp``
per sample (the same value: ``exp`` is monotone).
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass, field

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import chndtr, ndtri

from crowdplan.core import InvalidArgument
from crowdplan.costmaps.proxemics import PersonalSpace

# The kernel below must evaluate exactly the library's disc integral: same node count,
# window and isotropy test (private constants, imported rather than copied so they cannot drift).
from crowdplan.humans.occupancy import _ISOTROPIC_RTOL, _WINDOW_SIGMAS, QUADRATURE_NODES
from crowdplan.humans.prediction import LinearHumanModel
from crowdplan.humans.state import Pedestrians
from crowdplan.maps.collision import DiscChecker
from crowdplan.maps.grid import OccupancyGrid, UnknownPolicy
from crowdplan.maps.traversal import segment_integrals

__all__ = ["GridIndex", "PeopleCost", "PlaneSpace", "SpaceTimeSpace", "points_in_boxes"]

# Below this bound a pair's overlap probability is rounding noise (Phi_c(8) ~ 6e-16).
_NEGLIGIBLE = 1e-15

# Rows (32 bytes each) the kernel's first pass may write isotropic pairs to; a call that
# could have more and does runs a second pass over the edges that have them.
_ISO_ROWS = 1 << 21


# Up to this many points a query compares all stored keys in one compiled pass (a few
# microseconds for 4000 points in 3-D), faster than reading 27 buckets from Python;
# beyond it the buckets keep queries O(1) in the number of points.
_SCAN_BELOW = 4096


class GridIndex:
    """Uniform bucket hash of points (ids with key coordinates), with insertion and deletion.

    Small queries read the ``3^dim`` or so buckets they overlap (dictionary
    look-ups on integer cell tuples); a query box spanning more cells than
    there are occupied buckets (the people's reach boxes, obstacle boxes open
    in time), or any query while the index holds at most ``scan_below``
    points (default 4096), is answered by one compiled pass over the stored keys
    instead, which is exact and costs O(n) array work rather than Python loops.

    Parameters
    ----------
    cell : float
        Bucket side in key units (the largest ball radius asked for).
    dim : int
        Number of key coordinates.
    scan_below : int
        Up to this many points, every query compares all stored keys.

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

    def __init__(self, cell: float, dim: int, scan_below: int = _SCAN_BELOW) -> None:
        if not cell > 0:
            raise InvalidArgument(f"index cell must be > 0, got {cell!r}")
        self.cell = float(cell)
        self.dim = int(dim)
        self.scan_below = int(scan_below)
        self._buckets: dict[tuple[int, ...], set[int]] = {}
        self._keys = np.full((64, self.dim), np.nan)  # row i: key of id i (NaN: absent)
        self._count = 0

    def _cell(self, key: ArrayLike) -> tuple[int, ...]:
        inv = 1.0 / self.cell
        return tuple(math.floor(float(c) * inv) for c in np.asarray(key, dtype=float))

    def insert(self, i: int, key: ArrayLike) -> None:
        """Add point ``i`` at ``key``."""
        i = int(i)
        k = np.asarray(key, dtype=float)
        if i >= len(self._keys):
            grown = np.full((max(2 * len(self._keys), i + 1), self.dim), np.nan)
            grown[: len(self._keys)] = self._keys
            self._keys = grown
        bucket = self._buckets.setdefault(self._cell(k), set())
        if i not in bucket:
            self._count += 1
        bucket.add(i)
        self._keys[i] = k

    def remove(self, i: int, key: ArrayLike) -> None:
        """Remove point ``i`` (which must have been inserted at ``key``)."""
        cell = self._cell(key)
        bucket = self._buckets[cell]
        if int(i) in bucket:
            self._count -= 1
        bucket.discard(int(i))
        if not bucket:
            del self._buckets[cell]
        self._keys[int(i)] = np.nan

    def box(self, lo: ArrayLike, hi: ArrayLike) -> NDArray[np.int64]:
        """Ids in every bucket overlapping the box ``[lo, hi]`` (a superset of the points in
        it; exactly the points in it when the stored keys are scanned)."""
        lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
        cells = self._cells(lo, hi)
        if cells is None:
            return _keys_in_box(self._keys, lo, hi)
        return self._walk(cells)

    def ball(
        self, centre: ArrayLike, radius: float, keys: NDArray[np.float64]
    ) -> NDArray[np.int64]:
        """Ids within Euclidean ``radius`` of ``centre``; ``keys[i]`` is the key of id ``i``."""
        c = np.asarray(centre, dtype=float)
        # c - radius rounds: a point on the sphere (d2 == r^2 below) can fall just outside
        # the unpadded box. Padding only adds candidates; the distance test decides.
        pad = radius * 1e-9 + 1e-12 * (np.abs(c) + 1.0)
        lo, hi = c - radius - pad, c + radius + pad
        cells = self._cells(lo, hi)
        if cells is None:
            return _keys_in_ball(self._keys, keys, c, lo, hi, radius * radius)
        ids = self._walk(cells)
        if len(ids) == 0:
            return ids
        d2 = np.sum((keys[ids] - c) ** 2, axis=1)
        return ids[d2 <= radius * radius]

    def _cells(self, lo: NDArray, hi: NDArray) -> list[tuple[int, int]] | None:
        """The first and last bucket per axis that the box ``[lo, hi]`` overlaps, or None
        where one compiled pass over the stored keys is cheaper than a Python walk over
        buckets: a huge box, or few points."""
        inv = 1.0 / self.cell
        cells = [
            (math.floor(max(float(a), -1e300) * inv), math.floor(min(float(b), 1e300) * inv))
            for a, b in zip(lo, hi)
        ]
        span = math.prod(max(b - a + 1, 0) for a, b in cells)  # Python ints: no overflow
        if span and (span > len(self._buckets) or self._count <= self.scan_below):
            return None
        return cells

    def _walk(self, cells: list[tuple[int, int]]) -> NDArray[np.int64]:
        """Ids in the buckets of the ``cells`` ranges (the empty ones skipped)."""
        ids: list[int] = []
        get = self._buckets.get
        for cell in itertools.product(*(range(a, b + 1) for a, b in cells)):
            bucket = get(cell)
            if bucket:
                ids.extend(bucket)
        return np.fromiter(ids, dtype=np.int64, count=len(ids))

    def __len__(self) -> int:
        return self._count


@nb.njit(cache=True, nogil=True, inline="always")
def _inside(keys, i, lo, hi):
    for d in range(keys.shape[1]):
        c = keys[i, d]
        if not (c >= lo[d] and c <= hi[d]):  # NaN (absent) is never inside
            return False
    return True


@nb.njit(cache=True, nogil=True)
def _keys_in_box(stored, lo, hi):
    """Rows of ``stored`` inside the closed box ``[lo, hi]``, ascending."""
    out = np.empty(stored.shape[0], np.int64)
    n = 0
    for i in range(stored.shape[0]):
        if _inside(stored, i, lo, hi):
            out[n] = i
            n += 1
    return out[:n]


@nb.njit(cache=True, nogil=True)
def _keys_in_ball(stored, keys, c, lo, hi, r2):
    """Rows of ``stored`` inside the box ``[lo, hi]`` whose ``keys`` row is within squared
    distance ``r2`` of ``c`` (summed in numpy's order), ascending."""
    out = np.empty(stored.shape[0], np.int64)
    n = 0
    for i in range(stored.shape[0]):
        if _inside(stored, i, lo, hi):
            d2 = 0.0
            for d in range(keys.shape[1]):
                diff = keys[i, d] - c[d]
                d2 += diff * diff
            if d2 <= r2:
                out[n] = i
                n += 1
    return out[:n]


@nb.njit(cache=True, nogil=True)
def _in_boxes_kernel(keys, lo, hi, out):
    for i in range(keys.shape[0]):
        for b in range(lo.shape[0]):
            inside = True
            for d in range(keys.shape[1]):
                c = keys[i, d]
                if not (c >= lo[b, d] and c <= hi[b, d]):  # NaN (absent) is never inside
                    inside = False
                    break
            if inside:
                out[i] = True
                break


def points_in_boxes(keys: ArrayLike, lo: ArrayLike, hi: ArrayLike) -> NDArray[np.bool_]:
    """Whether each point lies in at least one closed box ``[lo[b], hi[b]]`` (one compiled pass).

    Examples
    --------
    >>> keys = np.array([[0.0, 0.0], [2.0, 2.0], [np.nan, 0.0]])
    >>> points_in_boxes(keys, [[-1.0, -1.0]], [[1.0, 1.0]]).tolist()
    [True, False, False]
    """
    k = np.ascontiguousarray(keys, dtype=float)
    lo_a = np.ascontiguousarray(lo, dtype=float).reshape(-1, k.shape[1])
    hi_a = np.ascontiguousarray(hi, dtype=float).reshape(-1, k.shape[1])
    out = np.zeros(len(k), dtype=bool)
    if len(k) and len(lo_a):
        _in_boxes_kernel(k, lo_a, hi_a, out)
    return out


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
    fade : float
        Past the horizon both integrands are weighted by ``1 - (t - t0 - horizon) / fade``
        (clipped to ``[0, 1]``): people's influence ends ``fade`` s after the horizon
        (``0``: at it). ``inf`` (default) keeps the frozen prediction at full weight
        for ever, which is what :class:`~crowdplan.costmaps.predicted.PredictedOccupancy`
        computes.
    standing_max_std : float
        Cap on a standing person's predicted (isotropic) standard deviation, m, before the
        model's floor is added: the model's ``var = q tau^3 / 3 + (sigma_speed tau)^2``
        is a walker's heading noise, which for a standing person grows without bound (2 m
        at 5 s with the defaults) and covers a corridor. ``inf`` (default) is the model's,
        what :class:`~crowdplan.costmaps.predicted.PredictedOccupancy` computes.
    max_std : float
        Cap on *every* person's predicted standard deviation along each of its axes
        (heading and normal; a standing person's isotropic one), m, before the model's
        floor is added. ``inf`` (default): the model's. A finite cap keeps the prediction
        from looking emptier the farther ahead it goes (the spread grows as ``tau^1.5``
        and thins the probability out), the "freezing robot" effect: with it, meeting a
        person later is not cheaper than meeting them now.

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
    fade: float = math.inf
    standing_max_std: float = math.inf
    max_std: float = math.inf

    def __post_init__(self) -> None:
        if not (self.max_std > 0):
            raise InvalidArgument(f"max_std must be > 0 m (inf: the model's), got {self.max_std!r}")
        if not (self.standing_max_std > 0):
            raise InvalidArgument(
                f"standing_max_std must be > 0 m (inf: the model's), got {self.standing_max_std!r}"
            )
        if not (self.fade >= 0):
            raise InvalidArgument(f"fade must be >= 0 s (inf: no fade), got {self.fade!r}")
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
        if math.isfinite(self.max_std):  # every person, per axis (as the kernel)
            cap = self.max_std**2 + self.model.min_std**2
            var_e, var_n = np.minimum(var_e, cap), np.minimum(var_n, cap)
        if math.isfinite(self.standing_max_std):  # standing: isotropic, capped (as the kernel)
            _, _, moving = self._frames()
            cap = self.standing_max_std**2 + self.model.min_std**2
            var_e = np.where(moving[None], var_e, np.minimum(var_e, cap))
            var_n = np.where(moving[None], var_n, np.minimum(var_n, cap))
        return np.sqrt(var_e), np.sqrt(var_n)

    def _proxemic_spread(self) -> NDArray[np.float64]:
        """The widest of each person's proxemic spreads (front, side, rear), m."""
        return np.maximum.reduce(self.space.spreads(self.people.speeds))

    def _tau(self, t: ArrayLike) -> NDArray[np.float64]:
        return np.clip(np.asarray(t, dtype=float) - self.t0, 0.0, self.horizon)

    @functools.cached_property
    def _kernel_people(self) -> NDArray[np.float64]:
        """Per-person matrix of the kernel (columns ``_PX`` ...): the mean velocity, heading
        and "walking" flag as ``LinearHumanModel.predict`` computes them, the radius, and
        the proxemic frame, spreads and squared reach as ``proxemic_cost`` computes them."""
        people, model = self.people, self.model
        e, _, moving = self._frames()
        speeds = people.speeds
        walk = speeds if model.speed == "observed" else np.full_like(speeds, model.speed)
        vel = np.where(moving[:, None], walk[:, None] * e, people.velocities)
        pv = people.velocities
        p_speed = np.hypot(pv[:, 0], pv[:, 1])
        front, side, rear = self.space.spreads(p_speed)
        p_moving = p_speed >= self.space.min_speed
        p_e = np.where(
            p_moving[:, None], pv / np.where(p_moving, p_speed, 1.0)[:, None], [1.0, 0.0]
        )
        cut = max(self.proxemic_cutoff, _NEGLIGIBLE)
        # |d|^2 beyond which even the widest spread gives less than the cutoff; the slack
        # only keeps a few more pairs, whose values then fall below the cutoff anyway.
        reach2 = -2.0 * self._proxemic_spread() ** 2 * math.log(cut) * (1.0 + 1e-9)
        columns = (
            people.positions[:, 0], people.positions[:, 1], vel[:, 0], vel[:, 1],
            e[:, 0], e[:, 1], moving, people.radii, p_e[:, 0], p_e[:, 1], p_moving,
            front, side, rear, reach2,
        )  # fmt: skip
        return np.ascontiguousarray(np.column_stack(columns).astype(float))

    # -- the integrals -------------------------------------------------------
    def samples(self, A: NDArray, B: NDArray) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """Midpoint samples: ``(edge index, points (S, 2), times (S,), weights (S,))``.

        The weights include the fade past the horizon (:meth:`fade_weight`).
        """
        dt = B[:, 2] - A[:, 2]
        k = self._pieces(dt)
        seg = np.repeat(np.arange(len(A)), k)
        first = np.repeat(np.cumsum(k) - k, k)
        frac = (np.arange(len(seg)) - first + 0.5) / k[seg]
        pts = A[seg, :2] + frac[:, None] * (B[seg, :2] - A[seg, :2])
        ts = A[seg, 2] + frac * dt[seg]
        return seg, pts, ts, dt[seg] / k[seg] * self.fade_weight(ts)

    def fade_weight(self, t: ArrayLike) -> NDArray[np.float64]:
        """Weight of the people terms at absolute times ``t``: 1 up to the horizon, then a
        linear fade to 0 over ``fade`` seconds.

        Examples
        --------
        >>> crowd = Pedestrians([1], [[0.0, 0.0]], [[1.0, 0.0]])
        >>> PeopleCost(crowd, 0.0, 0.3, horizon=5.0, fade=2.0).fade_weight([1, 5, 6, 8]).tolist()
        [1.0, 1.0, 0.5, 0.0]
        """
        elapsed = np.asarray(t, dtype=float) - self.t0
        if math.isinf(self.fade):
            return np.ones_like(elapsed)
        if self.fade == 0:
            return np.where(elapsed <= self.horizon, 1.0, 0.0)
        return np.clip(1.0 - (elapsed - self.horizon) / self.fade, 0.0, 1.0)

    def mean_at(self, t: ArrayLike) -> NDArray[np.float64]:
        """Predicted mean positions at absolute times ``t`` (T,): (T, N, 2) (frozen past the
        horizon), the means :meth:`integrals` uses."""
        P = self._kernel_people
        tau = self._tau(np.atleast_1d(np.asarray(t, dtype=float)))
        return P[None, :, [_PX, _PY]] + tau[:, None, None] * P[None, :, [_VX, _VY]]

    def mean_deviation(
        self, other: PeopleCost, t_from: float, t_to: float = math.inf
    ) -> NDArray[np.float64]:
        """Largest distance, over the times ``[t_from, t_to]``, between each person's predicted
        mean here and in ``other`` (matched by id; ``inf`` for an id ``other`` lacks).

        Both means are piecewise linear in time with breaks at the two horizons' ends and
        constant after the later one, so the maximum is at an end or at a break: exact.

        Examples
        --------
        >>> a = PeopleCost(Pedestrians([1], [[0.0, 0.0]], [[1.0, 0.0]]), 0.0, 0.3, horizon=5.0)
        >>> b = PeopleCost(Pedestrians([1], [[0.2, 0.0]], [[1.0, 0.1]]), 0.2, 0.3, horizon=5.0)
        >>> a.mean_deviation(b, 0.2, 5.0).round(3).tolist()   # the 0.1 m/s drift over 4.8 s
        [0.48]
        """
        ends = [t_from, t_to, self.t0 + self.horizon, other.t0 + other.horizon]
        times = [min(max(t_from, e), max(t_from, t_to)) for e in ends]
        ours, theirs = self.mean_at(times), other.mean_at(times)
        where = {i: k for k, i in enumerate(other.people.ids.tolist())}
        out = np.full(len(self.people), np.inf)
        for j, i in enumerate(self.people.ids.tolist()):
            k = where.get(i)
            if k is not None:
                out[j] = float(np.max(np.hypot(*(ours[:, j] - theirs[:, k]).T)))
        return out

    @property
    def influence_end(self) -> float:
        """Absolute time after which no person adds any cost (``inf`` without a fade)."""
        return self.t0 + self.horizon + self.fade

    def _pieces(self, dt: NDArray) -> NDArray[np.int64]:
        return np.maximum(1, np.ceil(dt / self.cost_dt - 1e-9)).astype(np.int64)

    def integrals(self, A: ArrayLike, B: ArrayLike) -> tuple[NDArray, NDArray]:
        """``(prediction, proxemic)`` integrals (s) of the edges ``A[i] -> B[i]`` (E, 3).

        One compiled pass over edges, their midpoint samples and the people
        (``_integrals_kernel``); pairs are skipped only where the rigorous bound
        of the module notes is below the floor, first per edge, then per sample.
        """
        return self._integrals(A, B, fast=True)

    def _integrals(self, A: ArrayLike, B: ArrayLike, fast: bool) -> tuple[NDArray, NDArray]:
        """:meth:`integrals`; ``fast=False`` skips the kernel's shortcuts (for the tests)."""
        A = np.ascontiguousarray(np.asarray(A, dtype=float).reshape(-1, 3))
        B = np.ascontiguousarray(np.asarray(B, dtype=float).reshape(-1, 3))
        E = len(A)
        if E == 0 or len(self.people) == 0:
            return np.zeros(E), np.zeros(E)
        k = self._pieces(B[:, 2] - A[:, 2])
        first = np.cumsum(k) - k
        S = int(k.sum())
        seg = np.empty(S, np.int64)
        w, log_free, best = np.empty(S), np.empty(S), np.empty(S)
        P, par = self.kernel_args(fast)
        iso_count = np.zeros(E, np.int64)
        # Room for every pair the first pass can write (at most one per sample and person;
        # np.empty only reserves it), up to a cap past which a second pass writes them.
        iso = np.empty((min(S * len(P), _ISO_ROWS), 4))
        n_iso = _integrals_kernel(A, B, k, first, P, par, _QUAD, seg, w, log_free, best, iso,
                                  iso_count)  # fmt: skip
        if n_iso > len(iso):  # beyond the cap: the edges with such pairs again, writing all
            edges = np.flatnonzero(iso_count)
            offsets = np.cumsum(iso_count[edges]) - iso_count[edges]
            iso = np.empty((n_iso, 4))
            _iso_pairs(edges, offsets, A, B, k, first, P, par, _QUAD, seg, w, log_free, best, iso)
        if n_iso:  # isotropic pairs: their probabilities from scipy's non-central chi-square
            iso = iso[:n_iso]
            s_i, i_i = iso[:, 0].astype(np.int64), iso[:, 1].astype(np.int64)
            d2, var = iso[:, 2], iso[:, 3]
            R = self.robot_radius + self.people.radii[i_i]
            p = np.clip(chndtr(R * R / var, 2.0, d2 / var), 0.0, 1.0)
            with np.errstate(divide="ignore"):  # p = 1 -> log 0 -> probability exactly 1
                np.add.at(log_free, s_i, np.log1p(-p))
        return _edge_sums(seg, log_free, w, best, E)

    def kernel_args(self, fast: bool = True) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The compiled kernel's per-person matrix and scalar parameters (``_edge_pass``):
        what :meth:`integrals` hands it, and the lazy search
        (:mod:`crowdplan.planners.rrtx.lazy`) too."""
        thr = max(self.probability_floor, _NEGLIGIBLE)
        # A factor Phi_c(z) with z > z_p is below thr (the slack absorbs ndtri's rounding).
        z_p = float(-ndtri(thr)) * (1.0 + 1e-9) + 1e-12
        model = self.model
        par = np.array(
            [self.t0, self.horizon, model.noise_intensity, model.sigma_speed,
             model.min_std**2, self.robot_radius, z_p, thr,
             max(self.proxemic_cutoff, _NEGLIGIBLE), self.fade, self.standing_max_std**2,
             self.max_std**2, float(fast)],
            dtype=float,
        )  # fmt: skip
        return self._kernel_people, par

    def reach_boxes(
        self, t_from: float, t_to: float, pad_xy: float, pad_t: float, slice_dt: float = 1.0
    ) -> list[tuple[NDArray, NDArray]]:
        """Axis-aligned boxes in (x, y, t) outside which no edge end can have a nonzero cost.

        Each person's reach over time slices of ``slice_dt``: the path of the
        mean, widened by ``R + z sigma`` along each covariance axis (``z``
        from ``probability_floor``) and by the proxemic reach, plus ``pad_xy``
        (longest edge, m) and ``pad_t`` (longest edge duration, s).
        """
        t_to = min(t_to, self.influence_end)  # nobody weighs anything later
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


# ------------------------------------------------------------ compiled kernel
# The per-(sample, person) work of PeopleCost.integrals. It reproduces, pair by
# pair, crowdplan.humans.occupancy.disc_overlap_probability ("auto": eigenframe
# of the covariance, 48-point Gauss-Legendre along the major axis, zero beyond
# 8 major standard deviations) and crowdplan.costmaps.proxemics.proxemic_cost,
# with the same floating-point expressions, so the integrals agree with the
# library's models to rounding (tests/test_rrtx.py checks 1e-9 against
# PredictedOccupancy). Isotropic pairs (standing people, spreads capped on both axes,
# tau = 0) take _iso_probability's series for scipy's non-central chi-square CDF, which
# numba lacks; the few beyond its range (a spread far below the disc) are handed back
# to Python for scipy's.

_SQRTH = math.sqrt(0.5)
_SQRT_2PI = math.sqrt(2.0 * math.pi)
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(QUADRATURE_NODES)
# The window of the quadrature is the whole disc whenever the major spread is wide
# (beyond a few seconds of prediction, the common case): its angles are then fixed,
# computed here with the very expressions of _quadrature, so their sines are reused.
_TH_LO = math.asin(-1.0)
_HALF = 0.5 * (math.asin(1.0) - _TH_LO)
_FULL_THETA = _TH_LO + _HALF * (_GL_NODES + 1.0)
_QUAD = np.ascontiguousarray(
    np.stack([_GL_NODES, _GL_WEIGHTS, np.sin(_FULL_THETA), np.cos(_FULL_THETA)])
)

# Columns of the per-person matrix handed to the kernel.
_PX, _PY, _VX, _VY, _EX, _EY, _WALK, _RAD, _FX, _FY, _FWALK, _FRONT, _SIDE, _REAR, _REACH2 = range(
    15
)
# Entries of the scalar parameter vector.
# _FAST: 1 takes the shortcuts (full-window quadrature, one exp per proxemic maximum), 0 the
# plain node-by-node and person-by-person evaluation they are tested against.
_T0, _HOR, _Q, _SSPEED, _FLOOR, _RROBOT, _ZP, _THR, _CUT, _FADE, _SCAP, _VCAP, _FAST = range(13)


@nb.njit(cache=True, nogil=True, inline="always")
def _ndtr(a: float) -> float:
    """``scipy.special.ndtr``'s branches: erf near 0, erfc in the tails."""
    x = a * _SQRTH
    z = abs(x)
    if z < _SQRTH:
        return 0.5 + 0.5 * math.erf(x)
    y = 0.5 * math.erfc(z)
    return 1.0 - y if x > 0 else y


@nb.njit(cache=True, nogil=True, inline="always")
def _tail_bound(gap: float, std: float) -> float:
    """The module's one-axis bound: 1 when the gap is closed, else ``Phi_c(gap / std)``."""
    return 1.0 if gap <= 0 else _ndtr(-gap / std)


# ndtr(x) is exactly 1.0 in double for x >= _SURE (Phi_c(8.4) = 2.2e-17, below half an ulp
# of 1) and below 2.2e-17 for x <= -_SURE, which the full-window quadrature counts as 0.
_SURE = 8.4


@nb.njit(cache=True, nogil=True, inline="always")
def _ndtr_sure(a: float) -> float:
    """``_ndtr`` without the libm call where the value is 1.0 exactly or below 2.2e-17."""
    if a >= _SURE:
        return 1.0
    if a <= -_SURE:
        return 0.0
    return _ndtr(a)


@nb.njit(cache=True, nogil=True)
def _quadrature_full(c1, c2, s1, s2, r, quad, cache):
    """``_quadrature`` when its window is the whole disc, at half the transcendental calls.

    The nodes are symmetric (``theta_k = -theta_{n-1-k}``), so both of a mirrored
    pair have the same half-chord ``h`` and so the same band term: it is evaluated
    once, at node ``k``. The density factors as
    ``exp(-u^2 / 2 s1^2) exp(-c1^2 / 2 s1^2) exp(+-u c1 / s1^2)``: the first factor
    depends only on the node, ``s1`` and ``r``, which every walker at a sample (and
    every sample past the horizon) shares, and is kept in ``cache`` (``n / 2`` values,
    then the ``s1`` and ``r`` they are for); the last one serves both nodes of a pair
    (``x`` and ``1 / x``). A whole-disc window means ``8 s1 >= r + |c1|``, so every
    exponent is at most 32 in size (no overflow, relative rounding below 1e-14). The
    tabulated sines and cosines of a pair differ by at most one ulp, which moves the
    band by about ``1e-15`` (its slope is at most ``0.8 / s2`` per metre); the
    ``_SURE`` cut-offs change it by less than ``5e-17``. All far inside the module's
    1e-12 (``tests/test_rrtx_spaces.py`` checks them).
    """
    n2 = quad.shape[1] // 2
    inv_var = 1.0 / (s1 * s1)
    if cache[n2] != s1 or cache[n2 + 1] != r:
        for k in range(n2):
            u = r * quad[2, k]
            cache[k] = math.exp(-0.5 * u * u * inv_var)
        cache[n2], cache[n2 + 1] = s1, r
    scale = math.exp(-0.5 * c1 * c1 * inv_var) / (_SQRT_2PI * s1)
    beta = c1 * r * inv_var
    n = quad.shape[1]
    acc = 0.0
    for k in range(n2):
        h = r * quad[3, k]
        band = _ndtr_sure((h - c2) / s2) - _ndtr_sure((-h - c2) / s2)
        if band == 0.0:
            continue
        x = math.exp(beta * quad[2, k])  # exp(u c1 / s1^2); the mirror node has -u
        common = cache[k] * scale * band
        acc += quad[1, k] * common * x * h + quad[1, n - 1 - k] * common / x * (
            r * quad[3, n - 1 - k]
        )
    return acc * _HALF


@nb.njit(cache=True, nogil=True)
def _quadrature(c1, c2, s1, s2, r, quad, cache):
    """``occupancy._quadrature`` for one pair (offset ``(c1, c2)`` in the eigenframe).

    A whole-disc window goes to :func:`_quadrature_full` with ``cache`` (its node
    factors, ``quad.shape[1] // 2 + 2`` values; NaN-filled to start); an empty
    ``cache`` keeps the plain node-by-node sum (the tests' reference).
    """
    lo = min(max((c1 - _WINDOW_SIGMAS * s1) / r, -1.0), 1.0)
    hi = min(max((c1 + _WINDOW_SIGMAS * s1) / r, -1.0), 1.0)
    full = lo == -1.0 and hi == 1.0
    if full and cache.shape[0] > 0 and quad.shape[1] % 2 == 0:
        return _quadrature_full(c1, c2, s1, s2, r, quad, cache)
    th_lo, th_hi = math.asin(lo), math.asin(hi)
    half = 0.5 * (th_hi - th_lo)
    acc = 0.0
    for k in range(quad.shape[1]):
        if full:
            sin_t, cos_t = quad[2, k], quad[3, k]
        else:
            theta = th_lo + half * (quad[0, k] + 1.0)
            sin_t, cos_t = math.sin(theta), math.cos(theta)
        u, h = r * sin_t, r * cos_t
        z1 = (u - c1) / s1
        density = math.exp(-0.5 * z1 * z1) / (_SQRT_2PI * s1)
        band = _ndtr((h - c2) / s2) - _ndtr((-h - c2) / s2)
        acc += quad[1, k] * density * band * h
    return acc * half


# Half-exponents beyond which the series' exp() would underflow: such pairs go to scipy.
_ISO_SERIES_MAX = 700.0


@nb.njit(cache=True, nogil=True)
def _iso_probability(d2: float, var: float, radius2: float) -> float:
    """``P(|X| <= R)`` for ``X ~ N(mu, var I)`` in the plane, ``|mu|^2 = d2``: the
    non-central chi-square CDF with 2 degrees of freedom at ``R^2 / var``, non-centrality
    ``d2 / var`` (what ``occupancy`` computes with ``scipy.special.chndtr``), by Ding's
    series ``sum_i F_i t_i``: ``F_i`` the Poisson(``d2 / 2 var``) CDF at ``i``, ``t_i`` the
    Poisson(``R^2 / 2 var``) mass at ``i + 1``. Every term is positive (no cancellation),
    and the sum stops once the geometric bound on the rest is below 1e-17 of it (against
    scipy: 2.5e-13 relative at worst, 1e-14 absolute, ``tests/test_rrtx_spaces.py``).
    ``-1`` where an exponent passes ``_ISO_SERIES_MAX`` (the caller then asks scipy)."""
    y = 0.5 * radius2 / var
    mu = 0.5 * d2 / var
    if y > _ISO_SERIES_MAX or mu > _ISO_SERIES_MAX:
        return -1.0
    u = math.exp(-mu)  # Poisson(mu) mass at i
    cdf = u  # its CDF at i
    t = y * math.exp(-y)  # Poisson(y) mass at i + 1
    total = cdf * t
    i = 0
    while True:
        i += 1
        u *= mu / i
        cdf += u
        t *= y / (i + 1)
        total += cdf * t
        if i + 2 > y and t * y / (i + 2 - y) <= 1e-17 * total:
            return min(total, 1.0)


@nb.njit(cache=True, nogil=True, inline="always")
def _fade_weight(elapsed: float, horizon: float, fade: float) -> float:
    """Weight of the people terms ``elapsed`` s after the observation (module notes)."""
    if elapsed <= horizon:
        return 1.0
    if fade == math.inf:
        return 1.0
    if fade <= 0.0:
        return 0.0
    return max(1.0 - (elapsed - horizon) / fade, 0.0)


@nb.njit(cache=True, nogil=True, inline="always")
def _piece_min(f0: float, f1: float) -> float:
    """Least ``|f|`` over a linear piece from ``f0`` to ``f1``."""
    return 0.0 if f0 * f1 <= 0 else min(abs(f0), abs(f1))


@nb.njit(cache=True, nogil=True)
def _edge_pass(
    j, A, B, k_of, first, P, par, quad, seg, wts, log_free, best, iso, iso_at, work, cache
):
    """Samples of edge ``j``: weights, ``sum log(1 - P_i)`` and the proxemic maximum.

    Isotropic pairs are counted; with ``iso_at >= 0`` they are also written to
    ``iso`` rows ``iso_at, iso_at + 1, ...`` (sample, person, |offset|^2, variance), as
    far as ``iso`` has rows.
    Returns the count. ``work`` (2, N) holds the per-person flags and ``cache``
    :func:`_quadrature_full`'s node factors (empty: the plain sum), both reused
    from edge to edge (three fewer allocations per edge: 1-13% of the kernel, noisy A/B).
    """
    N = P.shape[0]
    t0, horizon, q, sigma_speed = par[_T0], par[_HOR], par[_Q], par[_SSPEED]
    floor_var, robot_radius, z_p, thr_p, prox_cut = (
        par[_FLOOR], par[_RROBOT], par[_ZP], par[_THR], par[_CUT]
    )  # fmt: skip
    fade = par[_FADE]
    stand_cap = par[_SCAP]
    var_cap = par[_VCAP]  # on every person's variance per axis (inf: none)
    fast = par[_FAST] > 0
    near_p, near_x = work[0], work[1]
    near_p[:] = False
    near_x[:] = False
    ta, tb = A[j, 2], B[j, 2]
    ax, ay, bx, by = A[j, 0], A[j, 1], B[j, 0], B[j, 1]
    # Past the fade every sample weighs 0: no person can matter (skip the bounds too).
    beyond = ta - t0 >= horizon + fade
    # Edge level (the module's bound): least |offset| along heading and normal, the
    # offset being linear on [ta, tc] and [tc, tb], tc the horizon's end in the edge.
    tc = min(max(t0 + horizon, ta), tb)
    span = tb - ta if tb > ta else 1.0
    fc = (tc - ta) / span
    cx, cy = ax + fc * (bx - ax), ay + fc * (by - ay)
    tau_a = min(max(ta - t0, 0.0), horizon)
    tau_c = min(max(tc - t0, 0.0), horizon)
    tau_b = min(max(tb - t0, 0.0), horizon)
    any_near = False
    for i in range(0 if beyond else N):
        px0, py0, vx, vy, e0, e1 = P[i, _PX], P[i, _PY], P[i, _VX], P[i, _VY], P[i, _EX], P[i, _EY]
        rax, ray = ax - (px0 + tau_a * vx), ay - (py0 + tau_a * vy)
        rcx, rcy = cx - (px0 + tau_c * vx), cy - (py0 + tau_c * vy)
        rbx, rby = bx - (px0 + tau_b * vx), by - (py0 + tau_b * vy)
        fa, fcc, fb = rax * e0 + ray * e1, rcx * e0 + rcy * e1, rbx * e0 + rby * e1
        d_e = min(_piece_min(fa, fcc), _piece_min(fcc, fb))
        fa, fcc, fb = -rax * e1 + ray * e0, -rcx * e1 + rcy * e0, -rbx * e1 + rby * e0
        d_n = min(_piece_min(fa, fcc), _piece_min(fcc, fb))
        # Variances never shrink with time: the largest is at the edge's end.
        vt = q * tau_b**3 / 3.0
        vl = (sigma_speed * tau_b) ** 2
        if P[i, _WALK] > 0:
            vl, vt = min(vl, var_cap) + floor_var, min(vt, var_cap) + floor_var
        else:
            vl = vt = min(vl + vt, stand_cap, var_cap) + floor_var
        s_e, s_n = math.sqrt(vl), math.sqrt(vt)
        R = robot_radius + P[i, _RAD]
        g_e, g_n = d_e - R, d_n - R
        if not (g_e > z_p * s_e or g_n > z_p * s_n):  # else one factor is below the floor
            near_p[i] = _tail_bound(g_e, s_e) * _tail_bound(g_n, s_n) >= thr_p
        near_x[i] = d_e * d_e + d_n * d_n <= P[i, _REACH2]
        any_near = any_near or near_p[i] or near_x[i]
    n_iso = 0
    s0, k = first[j], k_of[j]
    dt = tb - ta
    for m in range(k):
        s = s0 + m
        frac = (m + 0.5) / k
        px, py = ax + frac * (bx - ax), ay + frac * (by - ay)
        seg[s] = j
        elapsed = ta + frac * dt - t0
        fw = _fade_weight(elapsed, horizon, fade)
        wts[s] = dt / k * fw
        log_free[s] = 0.0
        best[s] = 0.0
        if not any_near or fw == 0.0:
            continue
        tau = min(max(elapsed, 0.0), horizon)
        # The model's variances depend on tau only, not on the person: the covariance
        # eigenframe of a walking person is its heading frame, and the major axis is
        # the lateral one once the lateral noise exceeds the longitudinal one.
        vt0 = q * tau**3 / 3.0
        vl0 = (sigma_speed * tau) ** 2
        vl, vt = min(vl0, var_cap) + floor_var, min(vt0, var_cap) + floor_var
        lat_major = vt >= vl
        major, minor = (vt, vl) if lat_major else (vl, vt)
        iso_walk = major - minor <= _ISOTROPIC_RTOL * major
        s_major, s_minor = math.sqrt(major), math.sqrt(minor)
        var_stand = min(vl0 + vt0, stand_cap, var_cap) + floor_var
        s_stand = math.sqrt(var_stand)
        lf, top, q_top = 0.0, 0.0, math.inf
        for i in range(N):
            if not (near_p[i] or near_x[i]):
                continue
            ox = P[i, _PX] + tau * P[i, _VX] - px  # mean minus robot
            oy = P[i, _PY] + tau * P[i, _VY] - py
            d2 = ox * ox + oy * oy
            if near_p[i]:
                if P[i, _WALK] > 0:
                    e0, e1 = P[i, _EX], P[i, _EY]
                    u0, u1 = (-e1, e0) if lat_major else (e0, e1)
                    s1, s2, isotropic, var = s_major, s_minor, iso_walk, major
                else:  # standing: isotropic, any frame
                    u0, u1 = 1.0, 0.0
                    s1, s2, isotropic, var = s_stand, s_stand, True, var_stand
                R = robot_radius + P[i, _RAD]
                c1 = ox * u0 + oy * u1
                c2 = oy * u0 - ox * u1
                g1, g2 = abs(c1) - R, abs(c2) - R
                if g1 > z_p * s1 or g2 > z_p * s2:
                    pass  # one factor of the bound is below the floor
                elif _tail_bound(g1, s1) * _tail_bound(g2, s2) < thr_p:
                    pass
                elif isotropic:
                    p = _iso_probability(d2, var, R * R)
                    if p >= 0.0:
                        lf += -math.inf if p >= 1.0 else math.log1p(-p)
                    else:  # beyond the series' range: scipy's, in Python
                        r = iso_at + n_iso
                        if iso_at >= 0 and r < iso.shape[0]:
                            iso[r, 0], iso[r, 1], iso[r, 2], iso[r, 3] = s, i, d2, var
                        n_iso += 1
                elif math.sqrt(d2) - R < _WINDOW_SIGMAS * s1:
                    p = min(max(_quadrature(c1, c2, s1, s2, R, quad, cache), 0.0), 1.0)
                    lf += -math.inf if p >= 1.0 else math.log1p(-p)
            if near_x[i] and d2 <= P[i, _REACH2]:  # else provably below the cutoff
                fx, fy = P[i, _FX], P[i, _FY]
                mm = -ox * fx - oy * fy
                lat = ox * fy - oy * fx
                side = P[i, _SIDE]
                if P[i, _FWALK] > 0:
                    s_long = P[i, _FRONT] if mm > 0 else P[i, _REAR]
                else:
                    s_long = side
                q_x = 0.5 * ((mm / s_long) ** 2 + (lat / side) ** 2)
                if fast:
                    # The largest Gaussian has the least exponent (exp is monotone): one
                    # exp per sample, after the loop, gives the same maximum.
                    q_top = min(q_top, q_x)
                else:
                    f = math.exp(-q_x)
                    if f >= prox_cut and f > top:
                        top = f
        if q_top < math.inf:
            f = math.exp(-q_top)
            top = f if f >= prox_cut else 0.0
        log_free[s] = lf
        best[s] = top
    return n_iso


@nb.njit(cache=True, nogil=True, inline="always")
def _add_sample(s, j, log_free, wts, best, pred, prox):
    """Sample ``s``'s terms added to edge ``j``'s integrals (the probability of meeting
    anyone, ``1 - prod(1 - P_i)``, and the proxemic maximum, times the sample's weight).
    One expression for the whole pass and the lazy search's single edges
    (:mod:`crowdplan.planners.rrtx.lazy`), so both give the same bits."""
    pred[j] += -math.expm1(log_free[s]) * wts[s]
    prox[j] += best[s] * wts[s]


@nb.njit(cache=True, nogil=True)
def _edge_sums(seg, log_free, wts, best, n_edges):
    """The edges' ``(prediction, proxemic)`` integrals from their samples, in sample order."""
    pred, prox = np.zeros(n_edges), np.zeros(n_edges)
    for s in range(seg.shape[0]):
        _add_sample(s, seg[s], log_free, wts, best, pred, prox)
    return pred, prox


@nb.njit(cache=True, nogil=True)
def _scratch(n, par, quad):
    """``_edge_pass``'s reusable arrays: person flags, and the node cache (NaN: none yet;
    empty when ``par[_FAST]`` is 0, which keeps the plain quadrature)."""
    size = quad.shape[1] // 2 + 2 if par[_FAST] > 0 else 0
    return np.zeros((2, n), dtype=np.bool_), np.full(size, np.nan)


@nb.njit(cache=True, nogil=True)
def _integrals_kernel(A, B, k_of, first, P, par, quad, seg, wts, log_free, best, iso, iso_count):
    """All edges (each writes only its own samples); the isotropic pairs counted per edge
    and written to ``iso``, edge after edge, as far as it has rows. Returns their number.

    Serial on purpose: the planner calls this hundreds of times per update on a
    few dozen edges (``extend``), where starting threads costs more than it saves.
    """
    work, cache = _scratch(P.shape[0], par, quad)
    at = 0
    for j in range(A.shape[0]):
        iso_count[j] = _edge_pass(
            j, A, B, k_of, first, P, par, quad, seg, wts, log_free, best, iso, at, work, cache
        )
        at += iso_count[j]
    return at


@nb.njit(cache=True, nogil=True)
def _iso_pairs(edges, offsets, A, B, k_of, first, P, par, quad, seg, wts, log_free, best, iso):
    """Second pass over the few edges with isotropic pairs, writing those pairs out."""
    work, cache = _scratch(P.shape[0], par, quad)
    for r in range(edges.shape[0]):
        _edge_pass(
            edges[r], A, B, k_of, first, P, par, quad, seg, wts, log_free, best, iso, offsets[r],
            work, cache,
        )  # fmt: skip
