"""The compiled people-cost kernel: predicted overlap probability and proxemic cost per sample.

:class:`~crowdplan.costmaps.people_cost.PeopleCost` integrates both along space-time
edges by the midpoint rule; the per-(sample, person) work runs here, in one numba pass.
It reproduces, pair by pair, :func:`crowdplan.humans.occupancy.disc_overlap_probability`
("auto": eigenframe of the covariance, 48-point Gauss-Legendre along the major axis, zero
beyond 8 major standard deviations) and :func:`crowdplan.costmaps.proxemics.proxemic_cost`,
with the same floating-point expressions, so the integrals agree with the library's models
to rounding (``tests/test_rrtx.py`` checks 1e-9 against ``PredictedOccupancy``).

Isotropic pairs (standing people, spreads capped on both axes, ``tau = 0``) take
:func:`_iso_probability`'s series for scipy's non-central chi-square CDF, which numba
lacks; the few beyond its range (a spread far below the disc) are handed back to Python
for scipy's. Two shortcuts keep every edge cost within 1e-12 relative of the plain
evaluation (``tests/test_rrtx_spaces.py``): the whole-disc quadrature at half the
transcendental calls (:func:`_quadrature_full`) and one ``exp`` per proxemic maximum.
``docs/design/rrtx.md`` ("The people-cost kernel") has the derivations and measurements.

The kernel reads a per-person matrix (columns ``_PX`` ... ``_REACH2``) and a scalar
parameter vector (entries ``_T0`` ... ``_FAST``), both made by
:meth:`~crowdplan.costmaps.people_cost.PeopleCost.kernel_args`; the lazy search
(:mod:`crowdplan.planners.rrtx.lazy`) calls :func:`edge_pass` and :func:`add_sample` on
single edges.

Examples
--------
>>> _iso_probability(0.0, 1.0, 4.0) == 1.0 - math.exp(-2.0)   # the disc of radius 2 at 0
True
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

# The kernel must evaluate exactly the library's disc integral: same node count, window and
# isotropy test (private constants, imported rather than copied so they cannot drift).
from crowdplan.humans.occupancy import ISOTROPIC_RTOL, QUADRATURE_NODES, WINDOW_SIGMAS

_SQRTH = math.sqrt(0.5)
_SQRT_2PI = math.sqrt(2.0 * math.pi)
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(QUADRATURE_NODES)
# The window of the quadrature is the whole disc whenever the major spread is wide
# (beyond a few seconds of prediction, the common case): its angles are then fixed,
# computed here with the very expressions of _quadrature, so their sines are reused.
_TH_LO = math.asin(-1.0)
_HALF = 0.5 * (math.asin(1.0) - _TH_LO)
_FULL_THETA = _TH_LO + _HALF * (_GL_NODES + 1.0)
QUAD = np.ascontiguousarray(
    np.stack([_GL_NODES, _GL_WEIGHTS, np.sin(_FULL_THETA), np.cos(_FULL_THETA)])
)

# Columns of the per-person matrix handed to the kernel.
_PX, _PY, _VX, _VY, _EX, _EY, WALK, _RAD, _FX, _FY, FWALK, _FRONT, _SIDE, _REAR, _REACH2 = range(15)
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
    lo = min(max((c1 - WINDOW_SIGMAS * s1) / r, -1.0), 1.0)
    hi = min(max((c1 + WINDOW_SIGMAS * s1) / r, -1.0), 1.0)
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
    """Weight of the people terms ``elapsed`` s after the observation (as
    :meth:`~crowdplan.costmaps.people_cost.PeopleCost.fade_weight`)."""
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
def edge_pass(
    j, A, B, k_of, first, P, par, quad, seg, wts, log_free, best, iso, iso_at, work, cache
):
    """Samples of edge ``j``: weights, ``sum log(1 - P_i)`` and the proxemic maximum.

    Isotropic pairs are counted; with ``iso_at >= 0`` they are also written to
    ``iso`` rows ``iso_at, iso_at + 1, ...`` (sample, person, ``|offset|^2``, variance), as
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
        if P[i, WALK] > 0:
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
        iso_walk = major - minor <= ISOTROPIC_RTOL * major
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
                if P[i, WALK] > 0:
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
                elif math.sqrt(d2) - R < WINDOW_SIGMAS * s1:
                    p = min(max(_quadrature(c1, c2, s1, s2, R, quad, cache), 0.0), 1.0)
                    lf += -math.inf if p >= 1.0 else math.log1p(-p)
            if near_x[i] and d2 <= P[i, _REACH2]:  # else provably below the cutoff
                fx, fy = P[i, _FX], P[i, _FY]
                mm = -ox * fx - oy * fy
                lat = ox * fy - oy * fx
                side = P[i, _SIDE]
                if P[i, FWALK] > 0:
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
def add_sample(s, j, log_free, wts, best, pred, prox):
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
        add_sample(s, seg[s], log_free, wts, best, pred, prox)
    return pred, prox


@nb.njit(cache=True, nogil=True)
def scratch(n, par, quad):
    """``edge_pass``'s reusable arrays: person flags, and the node cache (NaN: none yet;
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
    work, cache = scratch(P.shape[0], par, quad)
    at = 0
    for j in range(A.shape[0]):
        iso_count[j] = edge_pass(
            j, A, B, k_of, first, P, par, quad, seg, wts, log_free, best, iso, at, work, cache
        )
        at += iso_count[j]
    return at


@nb.njit(cache=True, nogil=True)
def _iso_pairs(edges, offsets, A, B, k_of, first, P, par, quad, seg, wts, log_free, best, iso):
    """Second pass over the few edges with isotropic pairs, writing those pairs out."""
    work, cache = scratch(P.shape[0], par, quad)
    for r in range(edges.shape[0]):
        edge_pass(
            edges[r], A, B, k_of, first, P, par, quad, seg, wts, log_free, best, iso, offsets[r],
            work, cache,
        )  # fmt: skip
