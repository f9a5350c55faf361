"""The people cost of space-time edges: predicted collision probability and proxemic cost.

:class:`PeopleCost` integrates, along a straight edge ``(p_a, t_a) -> (p_b, t_b)``, the
predicted probability that the robot's disc overlaps someone (exactly
:class:`crowdplan.costmaps.predicted.PredictedOccupancy`: linear model, observed speed,
continuous noise, people independent, times clamped to the prediction horizon) and the
proxemic cost (Kirby's Gaussian, :func:`crowdplan.costmaps.proxemics.proxemic_cost`, at
each person's predicted mean, maximum over people). Both use the midpoint rule on
``ceil(dt / cost_dt)`` equal pieces, so the cost is additive over edges, as RRTX needs.

People far from an edge are skipped by rigorous upper bounds, not a heuristic distance:
the disc lies in the square of half-side ``R`` aligned with the person's covariance axes,
so the overlap probability is at most ``Phi_c(z_long) Phi_c(z_lat)`` with
``z = (min |offset| - R) / sigma_max`` per axis over the edge's time window; a pair is
skipped when that bound is below ``probability_floor`` (``0`` keeps every pair above
1e-15, which matches ``PredictedOccupancy`` to rounding), and the proxemic Gaussian the
same way by ``proxemic_cutoff``. The per-(sample, person) work is the compiled kernel of
:mod:`crowdplan.costmaps.people_kernel`; ``docs/design/rrtx.md`` ("Spaces and the
people cost") has the bounds, the fade past the horizon and the spread caps.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import chndtr, ndtri

from crowdplan.core import InvalidArgument
from crowdplan.costmaps.people_kernel import (
    _PX,
    _PY,
    _VX,
    _VY,
    QUAD,
    _edge_sums,
    _integrals_kernel,
    _iso_pairs,
)
from crowdplan.costmaps.proxemics import PersonalSpace
from crowdplan.humans.prediction import LinearHumanModel
from crowdplan.humans.state import Pedestrians

#: ``Pedestrians`` (defined in :mod:`crowdplan.humans.state`) is what the cost is made
#: from; planners take it from here, as they reach people only through ``costmaps``.
__all__ = ["Pedestrians", "PeopleCost"]

# Below this bound a pair's overlap probability is rounding noise (Phi_c(8) ~ 6e-16).
_NEGLIGIBLE = 1e-15

# Rows (32 bytes each) the kernel's first pass may write isotropic pairs to; a call that
# could have more and does runs a second pass over the edges that have them.
_ISO_ROWS = 1 << 21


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
        of the module docstring is below the floor, first per edge, then per sample.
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
        n_iso = _integrals_kernel(A, B, k, first, P, par, QUAD, seg, w, log_free, best, iso,
                                  iso_count)  # fmt: skip
        if n_iso > len(iso):  # beyond the cap: the edges with such pairs again, writing all
            edges = np.flatnonzero(iso_count)
            offsets = np.cumsum(iso_count[edges]) - iso_count[edges]
            iso = np.empty((n_iso, 4))
            _iso_pairs(edges, offsets, A, B, k, first, P, par, QUAD, seg, w, log_free, best, iso)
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
        """The compiled kernel's per-person matrix and scalar parameters (``edge_pass``):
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
