"""The compiled people cost of :mod:`crowdplan.costmaps.people_cost` and its shortcuts.

The kernel's shortcuts (whole-disc quadrature at half the ``ndtr`` calls, one ``exp`` per
proxemic maximum) must leave every edge cost within 1e-12 relative of the plain evaluation:
checked against the plain kernel (``PeopleCost._integrals(..., fast=False)``, the code
before the shortcuts), against the library's models evaluated in numpy, and the disc
integral against scipy's adaptive quadrature of the model's integrand.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy import integrate
from scipy.special import chndtr, ndtr

from crowdplan.costmaps import people_cost as rrtx_people
from crowdplan.costmaps import people_kernel
from crowdplan.costmaps.people_cost import PeopleCost
from crowdplan.costmaps.people_kernel import QUAD, _quadrature
from crowdplan.costmaps.proxemics import proxemic_cost
from crowdplan.humans import LinearHumanModel, Pedestrians
from crowdplan.humans.occupancy import disc_overlap_probability

MODEL = LinearHumanModel(speed="observed", noise="continuous")


def _crowd(rng: np.random.Generator, n: int, standing: int = 0) -> Pedestrians:
    vel = rng.normal(0.0, 0.8, (n, 2))
    vel[:standing] = rng.normal(0.0, 0.03, (standing, 2))  # below the walking threshold
    radii = rng.uniform(0.2, 0.4, n)
    return Pedestrians(np.arange(n), rng.uniform(0, 8, (n, 2)), vel, radii=radii)


def _edges(rng: np.random.Generator, m: int, t0: float) -> tuple[np.ndarray, np.ndarray]:
    """Random forward edges over the horizon and far past it, some of them waits."""
    A = np.column_stack([rng.uniform(0, 8, (m, 2)), t0 + rng.uniform(0.0, 12.0, m)])
    step = rng.uniform(-1.2, 1.2, (m, 2))
    step[: m // 8] = 0.0  # waiting in place
    B = np.column_stack([A[:, :2] + step, A[:, 2] + rng.uniform(0.05, 3.5, m)])
    return A, B


def _edge_cost(A: np.ndarray, B: np.ndarray, pred: np.ndarray, prox: np.ndarray) -> np.ndarray:
    """SpaceTimeSpace's edge cost with its default weights (10, 1)."""
    return (B[:, 2] - A[:, 2]) + 10.0 * pred + prox


# ---------------------------------------------------------------- disc integral
def _plain_full(c1: float, c2: float, s1: float, s2: float, r: float) -> float:
    """The node-by-node sum of ``_quadrature`` over the whole disc (the code before)."""
    return _quadrature(c1, c2, s1, s2, r, QUAD, np.empty(0))


def _fast(c1: float, c2: float, s1: float, s2: float, r: float, cache=None) -> float:
    """``_quadrature`` with the shortcuts, on a fresh node cache unless one is given."""
    if cache is None:
        cache = np.full(QUAD.shape[1] // 2 + 2, np.nan)
    return _quadrature(c1, c2, s1, s2, r, QUAD, cache)


@settings(max_examples=300, deadline=None)
@given(
    c1=st.floats(-3.0, 3.0),
    c2=st.floats(-1.5, 1.5),
    s1=st.floats(0.05, 3.0),
    ratio=st.floats(1.0 / 60.0, 1.0),
    r=st.floats(0.3, 1.0),
)
@example(c1=0.0, c2=0.0, s1=0.5, ratio=0.1, r=0.65)  # the closed-loop cap (0.5 m / 0.05 m)
@example(c1=0.4, c2=0.62, s1=0.5, ratio=0.1, r=0.65)  # the band's edge near a node
@example(c1=0.046875, c2=0.0, s1=0.05078125, ratio=1.0, r=0.4375)  # 1.6e-14 from numpy's sum
@example(c1=0.015625, c2=0.0, s1=0.05, ratio=1.0, r=0.375)  # 1 + 9.7e-13 before the clip
def test_full_window_quadrature_equals_the_node_by_node_sum(c1, c2, s1, ratio, r) -> None:
    s2 = max(s1 * ratio, 0.05)
    s1 = max(s1, s2)
    fast = _fast(c1, c2, s1, s2, r)
    plain = _plain_full(c1, c2, s1, s2, r)
    assert abs(fast - plain) <= 1e-14
    # A node cache filled for another spread or radius is refreshed, one for the same kept.
    cache = np.full(QUAD.shape[1] // 2 + 2, np.nan)
    _fast(0.1, 0.0, s1 * 1.5, s2, r, cache)
    assert _fast(c1, c2, s1, s2, r, cache) == fast
    _fast(0.1, 0.0, s1, s2, r + 0.1, cache)
    assert _fast(c1, c2, s1, s2, r, cache) == fast
    assert _fast(c1, c2, s1, s2, r, cache) == fast
    # And the library's numpy version of the same integral: another summation order
    # (numpy's pairwise sum) and another factoring of each node's exponent. Each result
    # is within (nodes - 1 + ~8 roundings per node) eps of the exact sum of its terms
    # (all positive, total <= ~1), so they may differ by twice that: a probability near
    # 1 differed by 1.6e-14. The library clips to [0, 1], as the kernel does where it
    # uses the value (the 48-node rule overshot 1 by 9.7e-13 in the pinned case: a narrow
    # spread well inside the disc).
    cov = np.diag([s1 * s1, s2 * s2])
    lib = disc_overlap_probability([c1, c2], cov, [0.0, 0.0], r, method="quadrature")
    bound = 2 * (QUAD.shape[1] + 8) * np.finfo(float).eps * max(1.0, float(lib))
    assert abs(min(max(fast, 0.0), 1.0) - float(lib)) <= bound


def _adaptive(c1: float, c2: float, s1: float, s2: float, r: float) -> float:
    """The model's integral along the major axis by scipy's adaptive quadrature."""

    def integrand(u: float) -> float:
        h = math.sqrt(max(r * r - u * u, 0.0))
        band = ndtr((h - c2) / s2) - ndtr((-h - c2) / s2)
        return math.exp(-0.5 * ((u - c1) / s1) ** 2) / (math.sqrt(2 * math.pi) * s1) * band

    # The band's corners (h = |c2|) are where the integrand bends sharply.
    corners = [u for u in (-math.sqrt(max(r * r - c2 * c2, 0.0)),) if u > -r] or None
    if corners:
        corners = [corners[0], -corners[0]]
    value, _ = integrate.quad(
        integrand, -r, r, points=corners, epsabs=1e-14, epsrel=1e-12, limit=400
    )
    return value


@pytest.mark.parametrize(
    ("c1", "c2", "s1", "s2", "r"),
    [
        (0.0, 0.0, 0.5, 0.05, 0.65),  # the closed-loop cap, on the person
        (0.9, 0.3, 0.5, 0.05, 0.65),
        (-1.6, -0.5, 0.5, 0.05, 0.6),  # at the floor's reach
        (0.2, 0.7, 2.0, 0.05, 0.7),  # the uncapped spread 5 s out: axis ratio 40
        (0.5, -0.2, 1.0, 0.3, 1.0),
    ],
)
def test_full_window_quadrature_agrees_with_adaptive_quadrature(c1, c2, s1, s2, r) -> None:
    """Within the library's stated accuracy (1e-7 against adaptive 2-D quadrature)."""
    fast = _fast(c1, c2, s1, s2, r)
    assert fast > 1e-4  # the pair matters
    assert abs(fast - _adaptive(c1, c2, s1, s2, r)) <= 1e-7


# ------------------------------------------------------------------- edge costs
CONFIGS = [
    dict(),
    dict(max_std=0.5),  # the closed-loop rules
    dict(max_std=0.5, probability_floor=0.0),
    dict(fade=1.0, standing_max_std=0.4),
    dict(fade=0.0, probability_floor=1e-3, proxemic_cutoff=1e-2),
]


@pytest.mark.parametrize("config", CONFIGS)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_integrals_equal_the_plain_kernel_on_random_instances(config, seed) -> None:
    rng = np.random.default_rng(seed)
    people = _crowd(rng, 20, standing=2)
    pc = PeopleCost(people, t0=1.0, robot_radius=0.3, cost_dt=0.2, **config)
    A, B = _edges(rng, 400, t0=1.0)
    pred, prox = pc.integrals(A, B)
    pred0, prox0 = pc._integrals(A, B, fast=False)
    assert (pred > 0).sum() > 40 and (prox > 0).sum() > 40  # the people matter
    cost, cost0 = _edge_cost(A, B, pred, prox), _edge_cost(A, B, pred0, prox0)
    assert np.all(np.abs(cost - cost0) <= 1e-12 * cost0)
    assert np.max(np.abs(pred - pred0)) <= 1e-13
    assert np.allclose(prox, prox0, rtol=1e-15, atol=0.0)


def test_isotropic_pairs_beyond_the_first_pass_room_give_the_same_integrals(
    monkeypatch,
) -> None:
    """Isotropic pairs beyond the series' range (standing people with a 1 cm spread floor:
    the disc is 60 standard deviations wide) go to scipy: written by the first pass, or,
    past its room, by the second pass over the edges that have them: the same integrals
    to the bit."""
    rng = np.random.default_rng(4)
    people = _crowd(rng, 20, standing=4)
    sharp = LinearHumanModel(speed="observed", noise="continuous", min_std=0.01)
    pc = PeopleCost(people, t0=1.0, robot_radius=0.3, cost_dt=0.2, model=sharp)
    A, B = _edges(rng, 400, t0=1.0)
    # And motions past the standing people just after the observation (spread ~1 cm).
    at = np.repeat(people.positions[:4], 10, axis=0) + rng.normal(0, 0.1, (40, 2))
    A = np.vstack([A, np.column_stack([at - np.array([0.1, 0.0]), np.full(40, 1.0)])])
    B = np.vstack([B, np.column_stack([at + np.array([0.1, 0.0]), np.full(40, 1.4)])])
    one_pass = pc.integrals(A, B)
    monkeypatch.setattr(rrtx_people, "_ISO_ROWS", 5)
    calls = []
    second = rrtx_people._iso_pairs
    monkeypatch.setattr(rrtx_people, "_iso_pairs", lambda *a: calls.append(1) or second(*a))
    two_passes = pc.integrals(A, B)
    assert calls == [1]  # the room was too small
    assert np.array_equal(one_pass[0], two_passes[0]) and one_pass[0].max() > 0
    assert np.array_equal(one_pass[1], two_passes[1])


def test_isotropic_series_is_scipys_noncentral_chi_square() -> None:
    """``_iso_probability`` against ``scipy.special.chndtr`` (what ``occupancy`` calls for
    isotropic pairs) over spreads of 3 cm to 3 m, discs of 0.3-1.5 m and offsets up to 9
    standard deviations past the disc; beyond the series' range it answers -1."""
    rng = np.random.default_rng(11)
    var = 10 ** rng.uniform(-3, 1, 20000)
    R = rng.uniform(0.3, 1.5, 20000)
    d = rng.uniform(0, 1, 20000) * (R + 9 * np.sqrt(var))
    got = np.array([people_kernel._iso_probability(a, b, c) for a, b, c in zip(d * d, var, R * R)])
    want = chndtr(R * R / var, 2.0, d * d / var)
    inside = got >= 0
    assert inside.mean() > 0.9
    assert np.all(np.abs(got[inside] - want[inside]) <= 1e-14 + 1e-12 * want[inside])
    assert np.all((np.maximum(R * R, d * d) / var)[~inside] > 2 * people_kernel._ISO_SERIES_MAX)
    assert people_kernel._iso_probability(0.0, 1.0, 0.0) == 0.0
    assert people_kernel._iso_probability(0.0, 1.0, 4.0) == pytest.approx(1 - math.exp(-2), 1e-15)


def test_closed_loop_pairs_take_the_whole_disc_shortcut() -> None:
    """With the spread capped at 0.5 m, past the horizon every pair's window is the whole
    disc (8 major sigmas, 4 m, cover the 0.75 m disc from any offset inside), so the
    shortcut carries these edges, and they must equal the plain kernel's.  (That the
    branch is taken is by construction, not observed: the kernel does not report it.)"""
    rng = np.random.default_rng(5)
    people = _crowd(rng, 10)
    pc = PeopleCost(people, t0=0.0, robot_radius=0.35, max_std=0.5)
    A, B = _edges(rng, 300, t0=6.0)  # every sample past the 5 s horizon
    pred, _ = pc.integrals(A, B)
    assert (pred > 1e-3).sum() > 20
    assert np.max(np.abs(pred - pc._integrals(A, B, fast=False)[0])) <= 1e-13


def _reference(pc: PeopleCost, A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The integrals from the library's models, in numpy (no probability floor)."""
    seg, pts, ts, w = pc.samples(A, B)
    people, model = pc.people, pc.model
    tau = np.clip(ts - pc.t0, 0.0, pc.horizon)
    speeds = people.speeds
    walking = speeds >= model.speed_threshold
    e = np.where(walking[:, None], people.velocities / np.maximum(speeds, 1e-300)[:, None], [1, 0])
    nrm = np.column_stack([-e[:, 1], e[:, 0]])
    lat, lon = model.lateral_variance(tau), (model.sigma_speed * tau) ** 2
    floor = model.min_std**2
    free = np.ones(len(ts))
    top = np.zeros(len(ts))
    for i in range(len(people)):
        if walking[i]:
            v_e = np.minimum(lon, pc.max_std**2) + floor
            v_n = np.minimum(lat, pc.max_std**2) + floor
            vel = speeds[i] * e[i]
        else:
            v_e = v_n = np.minimum(lat + lon, min(pc.max_std, pc.standing_max_std) ** 2) + floor
            vel = people.velocities[i]
        cov = v_e[:, None, None] * np.outer(e[i], e[i]) + v_n[:, None, None] * np.outer(
            nrm[i], nrm[i]
        )
        mean = people.positions[i] + tau[:, None] * vel  # a standing person drifts as seen
        free *= 1.0 - disc_overlap_probability(mean, cov, pts, pc.robot_radius + people.radii[i])
        f = proxemic_cost(pts - mean, [[0.0, 0.0]], people.velocities[i : i + 1], pc.space)
        top = np.maximum(top, np.where(f < pc.proxemic_cutoff, 0.0, f))
    E = len(A)
    return np.bincount(seg, (1.0 - free) * w, minlength=E), np.bincount(seg, top * w, minlength=E)


@pytest.mark.parametrize("max_std", [math.inf, 0.5])
def test_integrals_match_the_library_models(max_std) -> None:
    """Against the library's disc integral and proxemic cost, walkers and standing people."""
    rng = np.random.default_rng(7)
    people = _crowd(rng, 12, standing=2)
    pc = PeopleCost(
        people, t0=1.0, robot_radius=0.3, probability_floor=0.0, max_std=max_std, model=MODEL
    )
    A, B = _edges(rng, 150, t0=1.0)
    pred, prox = pc.integrals(A, B)
    ref_pred, ref_prox = _reference(pc, A, B)
    assert (pred > 1e-3).sum() > 20
    cost, ref = _edge_cost(A, B, pred, prox), _edge_cost(A, B, ref_pred, ref_prox)
    assert np.all(np.abs(cost - ref) <= 1e-12 * ref)
    assert np.max(np.abs(pred - ref_pred)) <= 1e-13
    assert np.max(np.abs(prox - ref_prox)) <= 1e-13
